"""``tacdata schema draft``: a schema drafted from a recording validates, ingests and analyses."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.schema import load_schema

runner = CliRunner()


@pytest.fixture(scope="module")
def synthetic_mcap(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from tacdata.synth.export_mcap import export_mcap

    out = tmp_path_factory.mktemp("draft mcap")
    export_mcap(plug_session, out)
    return out


def _draft(recording: Path, out: Path) -> dict[str, object]:
    result = runner.invoke(app, ["schema", "draft", str(recording), "-o", str(out)])
    assert result.exit_code == 0, result.output
    load_schema(out)  # validates as written
    return yaml.safe_load(out.read_text())  # type: ignore[no-any-return]


def test_draft_of_a_tactile_mcap_ingests_and_goes_through_phases(
    synthetic_mcap: Path, tmp_path: Path
) -> None:
    doc = _draft(synthetic_mcap, tmp_path / "rig.yaml")
    text = (tmp_path / "rig.yaml").read_text()
    assert doc["clock"] == {"stream": "joint_states"} and doc["fps"] == 30
    assert doc["gripper"] == {"stream": "joint_states", "column": "position/gripper", "unit": "m"}
    views = doc["views"]
    assert isinstance(views, dict)
    assert sorted(v for v, spec in views.items() if spec["kind"] == "tactile") == [
        "left_wrist_left_tactile",
        "left_wrist_right_tactile",
    ]
    assert "action: the columns of actions_eef_pose" in text  # a command topic, not the next state
    ingest = runner.invoke(
        app,
        [
            "ingest",
            str(synthetic_mcap),
            "--schema",
            str(tmp_path / "rig.yaml"),
            "--out",
            str(tmp_path / "ds"),
        ],
    )
    assert ingest.exit_code == 0, ingest.output
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("draft/test", root=tmp_path / "ds", video_backend="pyav")
    assert ds.num_episodes == 3 and "observation.images.canvas" in ds.meta.video_keys
    q2, rig = tmp_path / "q2", tmp_path / "rig.yaml"
    phases = runner.invoke(  # on the recording: the canvas-only dataset has no tactile features
        app,
        ["phases", str(synthetic_mcap), "--schema", str(rig), "--out", str(q2), "--no-figures"],
    )
    assert phases.exit_code == 0, phases.output
    assert "3 episodes analysed" in phases.output


@pytest.mark.external
def test_drafts_of_real_recordings(external: Path, tmp_path: Path) -> None:
    rs = _draft(external / "lerobot/tests-artifacts-cameras/test_rs.bag", tmp_path / "rs.yaml")
    streams = rs["streams"]
    assert isinstance(streams, dict)
    depth = streams["device_0_sensor_0_depth_0"]
    assert depth["depth_max"] == 4000 and depth["time_source"] == "log"  # epoch header stamps
    assert "features" not in rs  # camera only
    assert "does not overlap the clock" in (tmp_path / "rs.yaml").read_text()
    joints = _draft(external / "plotjuggler/datasamples/fake_joint_state.bag", tmp_path / "joints.yaml")
    assert joints["clock"] == {"rate": 100}  # ~1 kHz topic resampled
    assert "views" not in joints and "canvas" not in joints
    ingest = runner.invoke(
        app,
        [
            "ingest",
            str(external / "plotjuggler/datasamples/fake_joint_state.bag"),
            "--schema",
            str(tmp_path / "joints.yaml"),
            "--out",
            str(tmp_path / "joints_ds"),
        ],
    )
    assert ingest.exit_code == 0, ingest.output
    ros2 = tmp_path / "ros2.yaml"
    doc = _draft(external / "rerun/rosbag2_2025_09_10-13_03_56_0.mcap", ros2)
    assert "left out (too few messages to align): /compressed_image (1 message)" in ros2.read_text()
    assert doc["clock"] == {"stream": "joint_state"}


@pytest.mark.external
def test_draft_of_a_recording_without_usable_topics_is_one_line(external: Path) -> None:
    result = runner.invoke(
        app, ["schema", "draft", str(external / "foxglove-mcap/conformance/NoData/NoData.mcap")]
    )
    assert result.exit_code == 2
    assert result.output.count("error:") == 1 and "no camera, tactile or numeric topic" in result.output


def test_draft_of_a_file_that_is_no_recording_says_why(tmp_path: Path) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_text("not a recording\n")
    result = runner.invoke(app, ["schema", "draft", str(bad)])
    assert result.exit_code == 2
    (line,) = result.output.strip().splitlines()  # the reason, not only "no topic", and the path once
    assert line == (
        f"error: file {bad}: not an MCAP file (starts with b'not a re', expected the MCAP magic); no camera, "
        "tactile or numeric topic with 2+ messages to draft a schema from (`tacdata inspect` lists what is "
        "there and what tacdata reads)"
    )


def test_draft_gives_png_compressed_depth_a_depth_max(tmp_path: Path) -> None:
    """image_transport's png plugin publishes 16-bit depth as ``16UC1; png compressed``."""
    import base64
    import json

    import cv2
    import numpy as np
    from mcap.writer import Writer

    depth = (np.arange(12 * 16, dtype=np.uint16).reshape(12, 16) * 50).astype(np.uint16)
    png = base64.b64encode(cv2.imencode(".png", depth)[1].tobytes()).decode()
    path = tmp_path / "depth.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        image = w.register_channel(
            "/camera/depth/compressed",
            "json",
            w.register_schema("sensor_msgs/msg/CompressedImage", "jsonschema", b"{}"),
        )
        joints = w.register_channel(
            "/joint_states", "json", w.register_schema("sensor_msgs/msg/JointState", "jsonschema", b"{}")
        )
        for i in range(30):
            t = 1_700_000_000_000_000_000 + i * 33_000_000
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            msg = {"header": {"stamp": stamp}, "format": "16UC1; png compressed", "data": png}
            w.add_message(image, log_time=t, publish_time=t, data=json.dumps(msg).encode())
            js = {
                "header": {"stamp": stamp},
                "name": ["j1"],
                "position": [0.1 * i],
                "velocity": [],
                "effort": [],
            }
            w.add_message(joints, log_time=t, publish_time=t, data=json.dumps(js).encode())
        w.finish()
    schema = _draft(path, tmp_path / "depth.yaml")
    streams = schema["streams"]
    assert isinstance(streams, dict)
    (spec,) = [s for s in streams.values() if s.get("key") == "/camera/depth/compressed"]
    assert spec["depth_max"] == 4000
