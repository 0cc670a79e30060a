"""Messages of types tacdata does not know (a rig's own FrankaState, a gripper's status) read as
tables of their numbers, by field path, when a schema declares the topic a ``kind: table`` stream."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.errors import DecodeError, SourceError
from tacdata.sources import open_episodes
from tacdata.sources.messages import MessageEpisode
from tacdata.sources.messages.fields import MAX_NUMBERS, NumericLayout
from tests.conftest import REPO
from tests.sources.test_geometry import drafted

T0 = 1_700_000_000_000_000_000

FRANKA = """uint8 MODE_IDLE=0
uint8 MODE_MOVE=2
std_msgs/Header header
float64[7] q
float64[7] dq
float64[16] o_t_ee
uint8 robot_mode
string last_error
"""
FINGER = "float64 position\nfloat64 contact_force\n"
GRIPPER = """std_msgs/Header header
float64 width
bool is_grasped
string status
uint8[] raw_frame
my_gripper/Finger[2] fingers
"""
TRACE = "std_msgs/Header header\nfloat64[] samples\n"


def _store() -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in (
        ("franka_msgs/msg/FrankaState", FRANKA),
        ("my_gripper/msg/Finger", FINGER),
        ("my_gripper/msg/Status", GRIPPER),
        ("my_rig/msg/Trace", TRACE),
    ):
        store.register(get_types_from_msg(text, name))
    return store


def _header(store: Any, t_ns: int) -> Any:
    types = store.types
    return types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="base"
    )


def _franka(store: Any, t_ns: int, q: np.ndarray) -> Any:
    return store.types["franka_msgs/msg/FrankaState"](
        header=_header(store, t_ns),
        q=np.asarray(q, dtype=np.float64),
        dq=np.zeros(7),
        o_t_ee=np.arange(16, dtype=np.float64),
        robot_mode=2,
        last_error="",
    )


def _gripper(store: Any, t_ns: int, width: float) -> Any:
    finger = store.types["my_gripper/msg/Finger"]
    return store.types["my_gripper/msg/Status"](
        header=_header(store, t_ns),
        width=width,
        is_grasped=width < 0.045,
        status="ok",
        raw_frame=np.zeros(64, dtype=np.uint8),  # a payload, not 64 columns
        fingers=[
            finger(position=width / 2, contact_force=1.0),
            finger(position=-width / 2, contact_force=2.0),
        ],
    )


def _write(path: Path, store: Any, topics: dict[str, tuple[str, list[tuple[int, Any]]]]) -> Path:
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        for topic, (msgtype, msgs) in topics.items():
            text, _ = store.generate_msgdef(msgtype, ros_version=2)
            channel = w.register_channel(topic, "cdr", w.register_schema(msgtype, "ros2msg", text.encode()))
            for t, msg in msgs:
                w.add_message(
                    channel, log_time=t + 700, publish_time=t, data=store.serialize_cdr(msg, msgtype)
                )
        w.finish()
    return path


def _episode(path: Path, *tables: str) -> MessageEpisode:
    (ep,) = open_episodes(path, options={"numeric_topics": list(tables)})
    assert isinstance(ep, MessageEpisode)
    return ep


def test_numbers_by_field_path_from_cdr(tmp_path: Path) -> None:
    store = _store()
    times = [T0 + i * 10_000_000 for i in range(5)]
    path = _write(
        tmp_path / "rig.mcap",
        store,
        {
            "/franka_state": (
                "franka_msgs/msg/FrankaState",
                [(t, _franka(store, t, np.full(7, 0.1 * i))) for i, t in enumerate(times)],
            ),
            "/gripper/status": (
                "my_gripper/msg/Status",
                [(t, _gripper(store, t, 0.08 - 0.01 * i)) for i, t in enumerate(times)],
            ),
        },
    )
    ep = _episode(path, "/franka_state", "/gripper/status")
    state = ep.read_table("/franka_state")
    q = [f"q[{i}]" for i in range(7)]
    assert list(state.columns) == [
        *q,
        *(f"dq[{i}]" for i in range(7)),
        *(f"o_t_ee[{i}]" for i in range(16)),
        "robot_mode",
    ]
    assert state.time_ns.tolist() == times  # header stamps, the header itself is no column
    np.testing.assert_allclose(state.columns["q[3]"], 0.1 * np.arange(5))
    assert state.columns["robot_mode"].tolist() == [2.0] * 5
    assert list(ep.read_table("/franka_state", field="q").columns) == q
    grip = ep.read_table("/gripper/status")
    assert list(grip.columns) == [
        "width",
        "is_grasped",
        "fingers[0]/position",
        "fingers[0]/contact_force",
        "fingers[1]/position",
        "fingers[1]/contact_force",
    ]  # no strings, no byte payload
    np.testing.assert_allclose(grip.columns["width"], 0.08 - 0.01 * np.arange(5))
    assert grip.columns["is_grasped"].tolist() == [0, 0, 0, 0, 1]
    assert ep.read_table("/gripper/status", field="fingers[1]").columns["contact_force"].tolist() == [2.0] * 5
    assert {s.name for s in ep.streams()} >= {"/franka_state", "/gripper/status"}
    shown = CliRunner().invoke(app, ["inspect", str(path)])
    assert shown.exit_code == 0, shown.output
    assert (
        "numbers q[0], q[1], q[2], q[3], q[4], q[5], ... (31 columns) (declare it a `kind: table`"
        in shown.output
    )
    out = tmp_path / "draft.yaml"
    drafted = CliRunner().invoke(app, ["schema", "draft", str(path), "--out", str(out)])
    assert drafted.exit_code == 2  # nothing tacdata knows to draft from: the error names them
    assert "/franka_state, /gripper/status are of a type tacdata does not know" in drafted.output


def test_undeclared_topic_names_the_fix_and_length_changes_are_errors(tmp_path: Path) -> None:
    store = _store()
    trace = store.types["my_rig/msg/Trace"]
    msgs = [
        (T0 + i, trace(header=_header(store, T0 + i), samples=np.ones(3 if i < 2 else 4))) for i in range(4)
    ]
    path = _write(tmp_path / "trace.mcap", store, {"/trace": ("my_rig/msg/Trace", msgs)})
    (plain,) = open_episodes(path)
    with pytest.raises(SourceError, match=r"my_rig/msg/Trace.*declare the topic as a `kind: table` stream"):
        plain.read_table("/trace")  # type: ignore[attr-defined]
    with pytest.raises(
        DecodeError, match=r"array samples has 4 values where the first message had 3 \(row 3\)"
    ) as err:
        _episode(path, "/trace").read_table("/trace")
    assert err.value.stream == "/trace" and str(err.value.file) == str(path)


def test_json_protobuf_like_and_oversized_messages() -> None:
    layout = NumericLayout.of({"header": {"stamp": 1}, "arm": {"q": [0.0, 1.0]}, "mode": "idle", "ok": True})
    assert layout.columns == ["arm/q[0]", "arm/q[1]", "ok"]
    assert layout.row({"arm": {"q": [2.0, 3.0]}, "ok": False, "mode": "x"}).tolist() == [2.0, 3.0, 0.0]
    with pytest.raises(ValueError, match="field arm/q is missing"):
        layout.row({"ok": True})
    with pytest.raises(ValueError, match="array arm/q holds values that are not numbers"):
        layout.row({"arm": {"q": ["a", "b"]}, "ok": True})
    with pytest.raises(ValueError, match="field ok is not a number: 'yes'"):
        layout.row({"arm": {"q": [0, 0]}, "ok": "yes"})
    foxglove = NumericLayout.of({"timestamp": {"sec": 1, "nsec": 2}, "width": 640, "K": [1.0, 0.0]})
    assert foxglove.columns == ["width", "K[0]", "K[1]"]  # its timestamp is the row's time
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration

    calibration = CameraCalibration(width=640, height=480, D=[0.1, 0.2], K=[1.0] * 9)
    calibration.timestamp.seconds = 3
    proto = NumericLayout.of(calibration)  # protobuf: fields from the descriptor, repeated as arrays
    assert proto.columns[:5] == ["width", "height", "D[0]", "D[1]", "K[0]"]
    assert proto.row(calibration)[:4].tolist() == [640.0, 480.0, 0.1, 0.2]
    with pytest.raises(ValueError, match=f"more than {MAX_NUMBERS} numbers"):
        NumericLayout.of({"spectrum": list(range(MAX_NUMBERS + 1))})


def _rewrite_with_custom_types(src: Path, out: Path) -> tuple[Path, np.ndarray]:
    """The synthetic MCAP with ``/joint_states`` replaced by a FrankaState (j1..j7) and a gripper
    status (the gripper joint), every other channel copied as recorded; and the positions."""
    from rosbags.typesys import Stores, get_typestore

    standard = get_typestore(Stores.ROS2_HUMBLE)
    store = _store()
    positions = []
    with src.open("rb") as f, out.open("wb") as g:
        reader = make_reader(f)
        w = Writer(g)
        w.start(profile="ros2")
        channels: dict[int, int] = {}
        franka = gripper = -1
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic == "/joint_states":
                if franka < 0:
                    franka, gripper = (
                        w.register_channel(
                            topic,
                            "cdr",
                            w.register_schema(
                                name, "ros2msg", store.generate_msgdef(name, ros_version=2)[0].encode()
                            ),
                        )
                        for topic, name in (
                            ("/franka_state", "franka_msgs/msg/FrankaState"),
                            ("/gripper/status", "my_gripper/msg/Status"),
                        )
                    )
                js = standard.deserialize_cdr(message.data, "sensor_msgs/msg/JointState")
                stamp = js.header.stamp.sec * 10**9 + js.header.stamp.nanosec
                positions.append(np.asarray(js.position, dtype=np.float64))
                for channel_id, msgtype, msg in (
                    (franka, "franka_msgs/msg/FrankaState", _franka(store, stamp, js.position[:7])),
                    (gripper, "my_gripper/msg/Status", _gripper(store, stamp, float(js.position[7]))),
                ):
                    w.add_message(
                        channel_id,
                        log_time=message.log_time,
                        publish_time=message.publish_time,
                        data=store.serialize_cdr(msg, msgtype),
                    )
                continue
            if channel.id not in channels:
                sid = w.register_schema(schema.name, schema.encoding, schema.data) if schema else 0
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, sid, dict(channel.metadata)
                )
            w.add_message(
                channels[channel.id],
                log_time=message.log_time,
                publish_time=message.publish_time,
                data=message.data,
            )
        w.finish()
    return out, np.stack(positions)


@pytest.mark.slow
def test_ingest_reads_state_and_gripper_from_custom_types(
    export: Callable[..., Path], tmp_path: Path
) -> None:
    """A schema whose state and gripper come from a rig's own message types ingests as the
    JointState one would: the state is the recorded positions, row for row."""
    from tacdata.ingest import ingest
    from tacdata.schema import load_schema

    src = sorted(export("mcap_ros2").rglob("*.mcap"))[0]
    path, positions = _rewrite_with_custom_types(src, tmp_path / "custom.mcap")
    doc = yaml.safe_load((REPO / "schemas" / "flexiv_intac_mcap.yaml").read_text())
    doc["streams"]["joint_position"] = {"kind": "table", "key": "/franka_state", "field": "q"}
    doc["streams"]["gripper_status"] = {"kind": "table", "key": "/gripper/status"}
    doc["features"]["observation.state"] = {
        "stream": "joint_position",
        "columns": [{"column": f"q[{i}]", "name": f"j{i + 1}"} for i in range(7)],
    }
    doc["features"]["observation.state.gripper"] = {
        "stream": "gripper_status",
        "columns": [{"column": "width", "name": "gripper"}],
    }
    doc["gripper"] = {"stream": "gripper_status", "column": "width", "unit": "m"}
    schema_file = tmp_path / "custom.yaml"
    schema_file.write_text(yaml.safe_dump(doc, sort_keys=False))
    result = ingest([path], schema=load_schema(schema_file), out=tmp_path / "ds", workers=1)
    assert result.ok, result.failed
    table = pq.read_table(tmp_path / "ds" / "data" / "chunk-000" / "file-000.parquet")
    state = np.asarray(table.column("observation.state").to_pylist())
    gripper = np.asarray(table.column("observation.state.gripper").to_pylist()).reshape(len(state), -1)[:, 0]
    assert len(state) == len(positions)
    np.testing.assert_allclose(state, positions[:, :7], rtol=0, atol=1e-6)
    np.testing.assert_allclose(gripper, positions[:, 7], rtol=0, atol=1e-6)
    info = json.loads((tmp_path / "ds" / "meta" / "info.json").read_text())
    assert info["features"]["observation.state"]["names"] == [f"j{i}" for i in range(1, 8)]


def test_a_list_of_messages_that_shrinks_is_named() -> None:
    first = {"transforms": [{"x": 1.0}, {"x": 2.0}]}
    layout = NumericLayout.of(first)
    assert layout.columns == ["transforms[0]/x", "transforms[1]/x"]
    with pytest.raises(ValueError, match=r"list transforms has no item 1 \(the first message had one\)"):
        layout.row({"transforms": [{"x": 1.0}]})


def test_a_ros1_bag_of_a_custom_type_reads_from_its_embedded_definition(tmp_path: Path) -> None:
    """rosbags' dataclasses (bags) give the same columns as mcap_ros2's classes (MCAP)."""
    from rosbags.rosbag1 import Writer as Bag1Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(FRANKA, "franka_msgs/msg/FrankaState"))
    types = store.types
    path = tmp_path / "franka.bag"
    with Bag1Writer(path) as w:
        conn = w.add_connection("/franka_state", "franka_msgs/msg/FrankaState", typestore=store)
        for i in range(4):
            t = T0 + i * 1_000_000
            header = types["std_msgs/msg/Header"](
                seq=i,
                stamp=types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9),
                frame_id="",
            )
            msg = types["franka_msgs/msg/FrankaState"](
                header=header,
                q=np.full(7, float(i)),
                dq=np.zeros(7),
                o_t_ee=np.zeros(16),
                robot_mode=1,
                last_error="",
            )
            w.write(conn, t, store.serialize_ros1(msg, "franka_msgs/msg/FrankaState"))
    whole = _episode(path, "/franka_state").read_table("/franka_state")
    assert list(whole.columns)[-2:] == ["o_t_ee[15]", "robot_mode"]  # not the constants MODE_IDLE...
    table = _episode(path, "/franka_state").read_table("/franka_state", field="q")
    assert list(table.columns) == [f"q[{i}]" for i in range(7)]
    assert table.columns["q[6]"].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert table.time_ns.tolist() == [T0 + i * 1_000_000 for i in range(4)]


def _humble_like_bag(path: Path, encoding: str) -> Path:
    """A ROS 2 sqlite3 bag of joint states and a FrankaState whose definition the recorder did
    not find (``encoding``: what rosbag2 then writes, ``unknown``), as Humble-era bags store none."""
    import sqlite3

    from rosbags.rosbag2 import Writer as Bag2Writer

    store = _store()
    joints = store.types["sensor_msgs/msg/JointState"]
    with Bag2Writer(path, version=8) as w:
        conn = w.add_connection("/franka_state", "franka_msgs/msg/FrankaState", typestore=store)
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for i in range(3):
            t = T0 + i * 1_000_000
            franka = _franka(store, t, np.full(7, float(i)))
            w.write(conn, t, store.serialize_cdr(franka, "franka_msgs/msg/FrankaState"))
            state = joints(
                header=_header(store, t),
                name=["j1"],
                position=np.array([float(i)]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            w.write(js, t, store.serialize_cdr(state, "sensor_msgs/msg/JointState"))
    with sqlite3.connect(next(path.glob("*.db3"))) as db:
        db.execute(
            "UPDATE message_definitions SET encoding = ?, encoded_message_definition = '' "
            "WHERE topic_type = 'franka_msgs/msg/FrankaState'",
            (encoding,),
        )
    return path


@pytest.mark.parametrize("encoding", ["unknown", ""])
def test_a_bag_without_the_definition_reads_it_from_msg_paths(tmp_path: Path, encoding: str) -> None:
    bag = _humble_like_bag(tmp_path / "bag", encoding)
    with pytest.raises(
        DecodeError,
        match=r"point the source option msg_paths at the folder holding its package "
        r"\(franka_msgs/msg/FrankaState\.msg\)",
    ):
        _episode(bag, "/franka_state").read_table("/franka_state")
    workspace = tmp_path / "ws" / "src"
    (workspace / "other").mkdir(parents=True)
    with pytest.raises(DecodeError, match=r"no franka_msgs/msg/FrankaState\.msg under msg_paths"):
        options = {"numeric_topics": ["/franka_state"], "msg_paths": [str(workspace)]}
        next(iter(open_episodes(bag, options))).read_table("/franka_state")  # type: ignore[attr-defined]
    msg = workspace / "franka_ros2" / "franka_msgs" / "msg"
    msg.mkdir(parents=True)
    (msg / "FrankaState.msg").write_text(FRANKA)
    (ep,) = open_episodes(bag, {"numeric_topics": ["/franka_state"], "msg_paths": [str(tmp_path / "ws")]})
    table = ep.read_table("/franka_state", field="q")
    assert table.columns["q[0]"].tolist() == [0.0, 1.0, 2.0]
    assert table.time_ns.tolist() == [T0 + i * 1_000_000 for i in range(3)]
    assert ep.read_table("/joint_states").columns["position/j1"].tolist() == [0.0, 1.0, 2.0]
    if encoding:
        return  # the commands, once
    runner = CliRunner()
    blind = runner.invoke(app, ["inspect", str(bag)])
    assert "PROBLEM /franka_state: cannot decode" in blind.output and "msg_paths" in blind.output
    shown = runner.invoke(
        app, ["inspect", str(bag), "--msg-paths", f"{workspace / 'other'}:{tmp_path / 'ws'}"]
    )
    assert "numbers q[0], q[1]" in shown.output and "PROBLEM" not in shown.output, shown.output
    out = tmp_path / "schemas" / "rig.yaml"
    out.parent.mkdir()
    drafted = runner.invoke(app, ["schema", "draft", str(bag), "-o", str(out), "--msg-paths", str(workspace)])
    assert drafted.exit_code == 0, drafted.output
    assert yaml.safe_load(out.read_text())["source"]["options"]["msg_paths"] == "../ws/src"


def test_schema_msg_paths_are_relative_to_the_schema_file(tmp_path: Path) -> None:
    from tacdata.schema import load_schema
    from tacdata.sources.messages import schema_source_options

    doc = yaml.safe_load((REPO / "schemas" / "rerun_rosbag2.yaml").read_text())
    doc["source"]["options"]["msg_paths"] = "ws/src:/opt/ros/msgs"  # folders as in PATH
    (tmp_path / "rig").mkdir()
    (tmp_path / "rig" / "rig.yaml").write_text(yaml.safe_dump(doc))
    options = schema_source_options(load_schema(tmp_path / "rig" / "rig.yaml"))
    assert options["msg_paths"] == [str(tmp_path / "rig" / "ws/src"), "/opt/ros/msgs"]
    assert options["numeric_topics"] == ["/joint_state"]  # the schema's table streams


def test_draft_takes_a_gripper_status_of_its_own_type_as_the_gripper(tmp_path: Path) -> None:
    store = _store()
    joints = store.types["sensor_msgs/msg/JointState"]
    times = [T0 + i * 10_000_000 for i in range(20)]
    states = [
        (
            t,
            joints(
                header=_header(store, t),
                name=["j1", "j2"],
                position=np.array([0.1 * i, 0.0]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            ),
        )
        for i, t in enumerate(times)
    ]
    path = _write(
        tmp_path / "rig.mcap",
        store,
        {
            "/joint_states": ("sensor_msgs/msg/JointState", states),
            "/gripper/status": (
                "my_gripper/msg/Status",
                [(t, _gripper(store, t, 0.08 - 0.002 * i)) for i, t in enumerate(times)],
            ),
            "/franka_state": (
                "franka_msgs/msg/FrankaState",
                [(t, _franka(store, t, np.zeros(7))) for t in times],
            ),
        },
    )
    out = tmp_path / "rig.yaml"
    doc = drafted(path, out)
    (name,) = [n for n, spec in doc["streams"].items() if spec["key"] == "/gripper/status"]
    assert doc["gripper"]["stream"] == name and doc["gripper"]["column"] == "width"
    assert all(spec["key"] != "/franka_state" for spec in doc["streams"].values())  # named in the notes only
    assert "/franka_state (franka_msgs/msg/FrankaState) is a type tacdata does not know" in out.read_text()
    from tacdata.schema import load_schema

    (ep,) = open_episodes(path, schema=load_schema(out))
    assert ep.read_table("/gripper/status").columns["width"][0] == pytest.approx(0.08)


def test_msg_paths_keep_every_standard_type(tmp_path: Path) -> None:
    """A store with msg_paths is the standard one plus the folders' types (Foxglove's video too)."""
    from tacdata.sources.rosbag.decoders import FOXGLOVE_VIDEO, folder_typestore, standard_typestore

    msg = tmp_path / "franka_msgs" / "msg"
    msg.mkdir(parents=True)
    (msg / "FrankaState.msg").write_text(FRANKA)
    for ros in (1, 2):
        store, files = folder_typestore((str(tmp_path),), ros)
        assert (
            set(standard_typestore(ros).fielddefs) <= set(store.fielddefs)
            and FOXGLOVE_VIDEO in store.fielddefs
        )
        assert (
            "franka_msgs/msg/FrankaState" in store.fielddefs
            and files["franka_msgs/msg/FrankaState"] == msg / "FrankaState.msg"
        )
        assert (
            "franka_msgs/msg/FrankaState" not in standard_typestore(ros).fielddefs
        )  # the shared one untouched
