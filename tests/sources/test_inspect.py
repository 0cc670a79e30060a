"""``tacdata inspect`` on exported sessions: topics, counts, rates, gaps, JSON and exit codes."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.errors import DecodeError
from tacdata.inspect import format_report, inspect_path
from tacdata.sources import open_episodes

runner = CliRunner()


def test_inspect_lists_streams(synth_session: Path, export: Callable[..., Path]) -> None:
    report = inspect_path(export("mcap_protobuf_mixed"))
    assert report.ok and len(report.files) == 2
    (ep, *_) = open_episodes(synth_session)
    topics = {t.topic: t for t in report.files[0].topics}
    js = topics["/joint_states"]
    assert js.count == len(ep.read_table("observation.state.joint_position"))
    assert js.stream == "table" and js.detail.startswith("position/j1, position/j2")
    assert js.rate_hz == pytest.approx(30, rel=0.02)
    assert topics["/cameras/third_view"].detail == "128x96 rgb8"
    assert topics["/cameras/left_wrist_view"].detail == "128x96 jpeg"
    assert topics["/cameras/left_wrist_left_tactile"].detail == "hevc packets, first is a keyframe"
    assert topics["/cameras/left_wrist_left_tactile"].stream == "tactile"
    assert topics["/cameras/third_view"].stamp == "header (-5.0 ms from log time)"
    assert topics["/metadata"].stream == "text"
    text = format_report(report)
    assert "/cameras/left_wrist_right_tactile" in text and "foxglove.CompressedVideo" in text


def test_inspect_finds_gaps(synth_session: Path, export: Callable[..., Path]) -> None:
    """RGB cameras drop frames (drop_rate): each drop is a gap of about two periods."""
    report = inspect_path(export("bag1"), gap_factor=1.5)
    from tacdata.synth.recorder import GROUND_TRUTH_FILE

    truth = json.loads((synth_session / GROUND_TRUTH_FILE).read_text())["episodes"]
    dropped = truth[sorted(truth)[0]]["dropped_frames"]
    topics = {t.topic: t for t in report.files[0].topics}
    for cam, drops in dropped.items():
        if drops:
            assert len(topics[f"/cameras/{cam}"].gaps) >= min(len(drops), 5)


def test_cli_json_and_exit_codes(export: Callable[..., Path], tmp_path: Path) -> None:
    root = export("bag2_mcap")
    result = runner.invoke(app, ["inspect", str(root), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["ok"] and len(data["files"]) == 2
    assert {t["topic"] for t in data["files"][0]["topics"]} >= {"/joint_states", "/cameras/third_view"}
    src = sorted(export("mcap_ros2").rglob("*.mcap"))[0]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(src.read_bytes()[:-100])
    result = runner.invoke(app, ["inspect", str(cut)])
    assert result.exit_code == 1
    assert "ERROR: truncated: the file does not end with an MCAP footer" in result.output
    result = runner.invoke(app, ["inspect", str(tmp_path / "nothing.mcap")])
    assert result.exit_code == 2
    assert "does not exist" in result.output


def test_ros1_message_with_too_much_trailing_data_is_refused(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer

    from tacdata.sources.rosbag.decoders import standard_typestore

    store = standard_typestore(1)
    msg = store.types["std_msgs/msg/Float64"](data=1.5)
    path = tmp_path / "padded.bag"
    with Writer(path) as writer:
        conn = writer.add_connection("/width", "std_msgs/msg/Float64", typestore=store)
        writer.write(conn, 1, bytes(store.serialize_ros1(msg, "std_msgs/msg/Float64")) + b"\0" * 4)
        writer.write(conn, 2, bytes(store.serialize_ros1(msg, "std_msgs/msg/Float64")) + b"\0" * 40)
    (ep,) = open_episodes(path)
    with pytest.raises(
        DecodeError,
        match=r"stream /width, .*Float64 message is 48 bytes but its definition reads 8 "
        r"\(defect: \+40 bytes\)",
    ):
        ep.read_table("/width")
