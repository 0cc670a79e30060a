"""geometry_msgs poses, twists, wrenches and transforms read as named numeric columns."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import Writer
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.errors import DecodeError
from tacdata.sources import open_episodes
from tacdata.sources.messages import MessageEpisode
from tacdata.sources.messages.tables import VECTOR_FIELDS, TableBuilder
from tacdata.sources.messages.types import MessageKind, message_kind

T0 = 1_700_000_000_000_000_000


def _ros2_mcap(path: Path, topics: dict[str, tuple[str, list[Any]]]) -> Path:
    """An MCAP of ROS 2 CDR messages, as ``ros2 bag record -s mcap`` writes them."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        for topic, (msgtype, msgs) in topics.items():
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            schema = w.register_schema(msgtype, "ros2msg", text.encode())
            channel = w.register_channel(topic, "cdr", schema)
            for i, msg in enumerate(msgs):
                t = T0 + i * 10_000_000
                w.add_message(
                    channel, log_time=t + 500, publish_time=t, data=store.serialize_cdr(msg, msgtype)
                )
        w.finish()
    return path


def _stamped(i: int) -> tuple[Any, dict[str, Any]]:
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_HUMBLE).types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=T0 // 10**9, nanosec=i * 10_000_000), frame_id="base"
    )
    v3 = types["geometry_msgs/msg/Vector3"]
    return header, {
        "pose": types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=0.1 * i, y=0.2, z=0.3),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        "wrench": types["geometry_msgs/msg/Wrench"](
            force=v3(x=1.0, y=2.0, z=float(i)), torque=v3(x=0, y=0, z=-1.0)
        ),
        "twist": types["geometry_msgs/msg/Twist"](
            linear=v3(x=float(i), y=0, z=0), angular=v3(x=0, y=0, z=0.5)
        ),
    }


def drafted(path: Path, out: Path) -> dict[str, Any]:
    """``tacdata schema draft PATH --out OUT`` (it must succeed) and the schema it wrote."""
    import yaml

    result = CliRunner().invoke(app, ["schema", "draft", str(path), "--out", str(out)])
    assert result.exit_code == 0, result.output
    doc: dict[str, Any] = yaml.safe_load(out.read_text())
    return doc


def joint_states(n: int) -> list[Any]:
    """``n`` JointState messages of joints ``j1``, ``j2`` on :func:`_stamped`'s headers."""
    from rosbags.typesys import Stores, get_typestore

    joint_state = get_typestore(Stores.ROS2_HUMBLE).types["sensor_msgs/msg/JointState"]
    return [
        joint_state(
            header=_stamped(i)[0],
            name=["j1", "j2"],
            position=np.array([0.01 * i, 0.5]),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
        for i in range(n)
    ]


def test_every_geometry_type_has_a_kind_and_columns() -> None:
    for msgtype, fields in VECTOR_FIELDS.items():
        assert message_kind(msgtype) is MessageKind.VECTOR
        assert len({c for c, _ in fields}) == len(fields) > 0
    assert [c for c, _ in VECTOR_FIELDS["geometry_msgs/PoseStamped"]] == [
        *(f"position/{a}" for a in "xyz"),
        *(f"orientation/{a}" for a in "xyzw"),
    ]
    assert [c for c, _ in VECTOR_FIELDS["geometry_msgs/Vector3"]] == ["x", "y", "z"]
    assert message_kind("geometry_msgs/msg/WrenchStamped") is MessageKind.VECTOR


def test_stamped_cdr_messages_become_columns_on_header_time(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_HUMBLE).types
    msgs: dict[str, list[Any]] = {"pose": [], "wrench": [], "twist": []}
    for i in range(5):
        header, parts = _stamped(i)
        msgs["pose"].append(types["geometry_msgs/msg/PoseStamped"](header=header, pose=parts["pose"]))
        msgs["wrench"].append(types["geometry_msgs/msg/WrenchStamped"](header=header, wrench=parts["wrench"]))
        msgs["twist"].append(types["geometry_msgs/msg/TwistStamped"](header=header, twist=parts["twist"]))
    path = _ros2_mcap(
        tmp_path / "arm.mcap",
        {
            "/ee_pose": ("geometry_msgs/msg/PoseStamped", msgs["pose"]),
            "/ft_sensor": ("geometry_msgs/msg/WrenchStamped", msgs["wrench"]),
            "/servo/cmd": ("geometry_msgs/msg/TwistStamped", msgs["twist"]),
        },
    )
    (ep,) = open_episodes(path)
    assert isinstance(ep, MessageEpisode)
    pose = ep.read_table("/ee_pose")
    assert list(pose.columns) == [c for c, _ in VECTOR_FIELDS["geometry_msgs/PoseStamped"]]
    np.testing.assert_allclose(pose.columns["position/x"], 0.1 * np.arange(5))
    assert pose.time_ns.tolist() == [T0 + i * 10_000_000 for i in range(5)]  # header stamps
    position = ep.read_table("/ee_pose", field="position")
    assert list(position.columns) == ["x", "y", "z"]
    force = ep.read_table("/ft_sensor", field="force")
    assert force.columns["z"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert ep.read_table("/servo/cmd").columns["angular/z"].tolist() == [0.5] * 5
    result = CliRunner().invoke(app, ["inspect", str(path)])
    assert result.exit_code == 0, result.output
    assert "position/x, position/y, position/z, orientation/x" in result.output


def test_unstamped_json_pose_uses_log_time_and_missing_fields_are_named(tmp_path: Path) -> None:
    path = tmp_path / "pose.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema("geometry_msgs/msg/Pose", "jsonschema", b"{}")
        channel = w.register_channel("/pose", "json", schema)
        for i in range(3):
            msg = {"position": {"x": i, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
            w.add_message(channel, log_time=T0 + i, publish_time=T0 + i, data=json.dumps(msg).encode())
        w.finish()
    (ep,) = open_episodes(path)
    assert isinstance(ep, MessageEpisode)
    table = ep.read_table("/pose")
    assert table.time_ns.tolist() == [T0, T0 + 1, T0 + 2]
    assert table.columns["position/x"].tolist() == [0.0, 1.0, 2.0]
    builder = TableBuilder(MessageKind.VECTOR, "geometry_msgs/msg/Pose")
    with pytest.raises(DecodeError, match=r"message has no field orientation\.w"):
        builder.add({"position": {"x": 1, "y": 2, "z": 3}, "orientation": {"x": 0, "y": 0, "z": 0}}, 0)
    with pytest.raises(DecodeError, match=r"field position\.x is not a number: 'a'"):
        builder.add({"position": {"x": "a", "y": 2, "z": 3}, "orientation": {}}, 0)


def test_schema_draft_keeps_joint_states_as_the_state_and_names_pose_columns(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_HUMBLE).types
    joints, poses = joint_states(40), []
    for i in range(40):
        header, parts = _stamped(i)
        poses.append(types["geometry_msgs/msg/PoseStamped"](header=header, pose=parts["pose"]))
    path = _ros2_mcap(
        tmp_path / "rig.mcap",
        {
            "/ee_pose": ("geometry_msgs/msg/PoseStamped", poses),
            "/joint_states": ("sensor_msgs/msg/JointState", joints),
        },
    )
    schema = drafted(path, tmp_path / "rig.yaml")
    state = schema["features"]["observation.state"]
    assert [c["column"] for c in state["columns"]] == ["position/j1", "position/j2"]
    pose = next(f for k, f in schema["features"].items() if "ee_pose" in k)
    assert [c["name"] for c in pose["columns"]][:4] == [
        "position_x",
        "position_y",
        "position_z",
        "orientation_x",
    ]
