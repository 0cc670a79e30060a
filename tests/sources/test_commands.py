"""Command and teleop-device topics: trajectory_msgs/JointTrajectory and sensor_msgs/Joy as tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tacdata.errors import DecodeError, SourceError
from tacdata.sources import open_episodes
from tacdata.sources.messages import MessageEpisode
from tests.sources.test_geometry import T0, _ros2_mcap, _stamped, drafted, joint_states


def _types() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE).types


def _trajectory(i: int, names: list[str], values: list[float], points: int = 1) -> Any:
    types = _types()
    header, _ = _stamped(i)
    point = types["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array(values),
        velocities=np.zeros(len(values)),
        accelerations=np.zeros(0),
        effort=np.zeros(0),
        time_from_start=types["builtin_interfaces/msg/Duration"](sec=0, nanosec=10_000_000),
    )
    return types["trajectory_msgs/msg/JointTrajectory"](
        header=header, joint_names=names, points=[point] * points
    )


def _episode(path: Path) -> MessageEpisode:
    (ep,) = open_episodes(path)
    assert isinstance(ep, MessageEpisode)
    return ep


def test_joint_trajectory_is_its_first_point_by_joint_name(tmp_path: Path) -> None:
    msgs = [
        _trajectory(0, ["j1", "j2"], [0.0, 1.0]),
        _trajectory(1, ["j2", "j1"], [1.5, 0.5]),  # another order: matched by name
        _trajectory(2, ["j1", "j2"], [1.0, 2.0], points=3),
    ]
    path = _ros2_mcap(tmp_path / "cmd.mcap", {"/arm/command": ("trajectory_msgs/msg/JointTrajectory", msgs)})
    table = _episode(path).read_table("/arm/command", field="position")
    assert list(table.columns) == ["j1", "j2"]
    assert table.columns["j1"].tolist() == [0.0, 0.5, 1.0]
    assert table.columns["j2"].tolist() == [1.0, 1.5, 2.0]
    assert table.time_ns.tolist() == [T0 + i * 10_000_000 for i in range(3)]


def test_joint_trajectory_without_points_is_an_error(tmp_path: Path) -> None:
    empty = _trajectory(0, ["j1"], [0.0], points=0)
    path = _ros2_mcap(
        tmp_path / "empty.mcap", {"/arm/command": ("trajectory_msgs/msg/JointTrajectory", [empty])}
    )
    with pytest.raises((SourceError, DecodeError), match=r"joint trajectory has no points"):
        _episode(path).read_table("/arm/command")


def test_joy_axes_and_buttons(tmp_path: Path) -> None:
    types = _types()
    msgs = []
    for i in range(4):
        header, _ = _stamped(i)
        axes = np.array([0.1 * i, -0.5, 1.0], dtype=np.float32)
        buttons = np.array([i % 2, 0], dtype=np.int32)
        msgs.append(types["sensor_msgs/msg/Joy"](header=header, axes=axes, buttons=buttons))
    path = _ros2_mcap(tmp_path / "joy.mcap", {"/spacemouse": ("sensor_msgs/msg/Joy", msgs)})
    table = _episode(path).read_table("/spacemouse")
    assert list(table.columns) == ["axes[0]", "axes[1]", "axes[2]", "buttons[0]", "buttons[1]"]
    np.testing.assert_allclose(table.columns["axes[0]"], [0.0, 0.1, 0.2, 0.3], rtol=1e-6)
    assert table.columns["buttons[0]"].tolist() == [0.0, 1.0, 0.0, 1.0]
    assert list(_episode(path).read_table("/spacemouse", field="axes").columns) == [
        "axes[0]",
        "axes[1]",
        "axes[2]",
    ]


def test_schema_draft_takes_a_trajectory_topic_as_the_action(tmp_path: Path) -> None:
    joints = joint_states(40)
    commands = [_trajectory(i, ["j1", "j2"], [0.01 * i + 0.01, 0.5]) for i in range(40)]
    path = _ros2_mcap(
        tmp_path / "arm.mcap",
        {
            "/joint_trajectory": ("trajectory_msgs/msg/JointTrajectory", commands),
            "/joint_states": ("sensor_msgs/msg/JointState", joints),
        },
    )
    schema = drafted(path, tmp_path / "arm.yaml")
    features, streams = schema["features"], schema["streams"]
    assert streams[features["observation.state"]["stream"]]["key"] == "/joint_states"
    assert streams[features["action"]["stream"]]["key"] == "/joint_trajectory"
    assert [c["column"] for c in features["action"]["columns"]] == ["position/j1", "position/j2"]
