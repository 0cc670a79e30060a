"""A raw episode logged to .rrd and read back with rerun.dataframe."""

from __future__ import annotations

import av
import numpy as np
import pytest
import rerun as rr

from tacdata.sources import StreamKind
from tacdata.video import count_frames, iter_decoded
from tacdata.view import VideoMethod

from .conftest import Logged, blobs, read_column, read_static, scalars

_VIDEO_ENTITIES = (
    "visual/third_view",
    "visual/second_third_view",
    "visual/left_wrist_view",
    "tactile/left_wrist_left_tactile",
    "tactile/left_wrist_right_tactile",
)


def _entities(rrd) -> set[str]:
    schema = rr.dataframe.load_recording(rrd).schema()
    return {c.entity_path.lstrip("/") for c in schema.component_columns()}


def test_expected_entities_exist(raw_rrd: Logged) -> None:
    entities = _entities(raw_rrd.rrd)
    expected = {
        *_VIDEO_ENTITIES,
        "plots/gripper/width_mm",
        "plots/gripper/actions.eef_pose",
        "plots/joints/observation.state",
        "plots/eef/observation.state.eef_pose",
        "plots/eef/actions.eef_pose",
        "plots/tactile/c_t",
        "plots/tactile/keyframe_dropped",
        "episode/task",
        "episode/metadata",
        "episode/phases",
    }
    assert expected <= entities
    assert any(e.startswith("plots/phase/") for e in entities)


def test_videos_are_packets_one_sample_per_frame(raw_rrd: Logged) -> None:
    reader = raw_rrd.reader
    for info in reader.streams():
        if info.kind is StreamKind.TABLE:
            continue
        entity = f"{'tactile' if info.kind is StreamKind.TACTILE else 'visual'}/{info.name}"
        index, samples = read_column(raw_rrd.rrd, entity, "VideoStream:sample")
        frames = count_frames(info.path)
        assert len(samples) == frames == len(reader.frame_times_ns(info.name))
        assert np.all(np.diff(index) > 0), "each video frame has its own control step"
    assert {v.method for v in raw_rrd.log.videos} == {VideoMethod.STREAM}


def test_dropped_camera_frames_leave_gaps_not_shifts(raw_rrd: Logged) -> None:
    reader = raw_rrd.reader
    control = reader.read_table("observation.state.joint_position").time_ns
    times = reader.frame_times_ns("third_view")
    index, _ = read_column(raw_rrd.rrd, "visual/third_view", "VideoStream:sample")
    # each frame sits on the control step nearest its own capture time
    assert np.abs(control[index] - times).max() < 1e9 / 30 * 0.75
    recording = rr.dataframe.load_recording(raw_rrd.rrd)
    table = recording.view(index="timestamp", contents={"visual/third_view": ["VideoStream:sample"]})
    stamps = table.select().read_all().column("timestamp").to_numpy().astype(np.int64)
    np.testing.assert_array_equal(np.sort(stamps), times - control[0])


@pytest.mark.parametrize(
    ("entity", "codec"), [("tactile/left_wrist_left_tactile", "hevc"), ("visual/third_view", "h264")]
)
def test_logged_packets_decode_to_the_source_frames(raw_rrd: Logged, entity: str, codec: str) -> None:
    _, samples = read_column(raw_rrd.rrd, entity, "VideoStream:sample")
    ctx = av.CodecContext.create(codec, "r")
    decoded = []
    for sample in blobs(samples):
        decoded += [f.to_ndarray(format="rgb24") for f in ctx.decode(av.Packet(sample))]
    decoded += [f.to_ndarray(format="rgb24") for f in ctx.decode(None)]
    name = entity.split("/", 1)[1]
    path = next(s.path for s in raw_rrd.reader.streams() if s.name == name)
    source = list(iter_decoded(path))
    assert len(decoded) == len(source)
    for mine, theirs in zip(decoded, source, strict=True):
        np.testing.assert_array_equal(mine, theirs.image)


def test_scalars_equal_the_source_tables(raw_rrd: Logged) -> None:
    joints = raw_rrd.reader.read_table("observation.state.joint_position")
    _, width = read_column(raw_rrd.rrd, "plots/gripper/width_mm", "Scalars:scalars")
    np.testing.assert_allclose(scalars(width)[:, 0], joints.columns["gripper"] * 1000.0)
    index, position = read_column(raw_rrd.rrd, "plots/joints/observation.state", "Scalars:scalars")
    np.testing.assert_array_equal(index, np.arange(len(joints)))
    np.testing.assert_allclose(scalars(position), joints.matrix([f"j{i}" for i in range(1, 8)]))
    action = raw_rrd.reader.read_table("actions.eef_pose")
    _, command = read_column(raw_rrd.rrd, "plots/gripper/actions.eef_pose", "Scalars:scalars")
    np.testing.assert_allclose(scalars(command)[:, 0], action.columns["gripper.pos"] * 100.0)


def test_phases_and_keyframe_drops_on_the_timeline(raw_rrd: Logged) -> None:
    from tacdata.phases import PhaseOptions, analyse_episode
    from tacdata.schema import default_schema

    schema = default_schema()
    analysis = analyse_episode(
        raw_rrd.reader, options=PhaseOptions(), gripper=schema.gripper, tactile_streams=schema.tactile_streams
    )
    index, c_t = read_column(raw_rrd.rrd, "plots/tactile/c_t", "Scalars:scalars")
    np.testing.assert_array_equal(index, np.arange(1, analysis.frames))
    np.testing.assert_allclose(scalars(c_t)[:, 0], analysis.c_t[1:])
    dropped, _ = read_column(raw_rrd.rrd, "plots/tactile/keyframe_dropped", "Scalars:scalars")
    np.testing.assert_array_equal(dropped, np.flatnonzero(analysis.dropped))
    labels = analysis.phase_labels()
    covered = []
    for label in set(labels):
        at, _ = read_column(raw_rrd.rrd, f"plots/phase/{label}", "Scalars:scalars")
        assert all(labels[i] == label for i in at)
        covered += list(at)
    assert sorted(covered) == list(range(analysis.frames))
    _, lines = read_column(raw_rrd.rrd, "episode/phases", "TextLog:text")
    assert any("transition" in str(v) for v in lines.to_pylist())


def test_task_and_metadata_documents(raw_rrd: Logged) -> None:
    task = read_static(raw_rrd.rrd, "episode/task", "TextDocument:text").to_pylist()[0][0]
    assert task == raw_rrd.reader.metadata()["language_instruction"]
    doc = read_static(raw_rrd.rrd, "episode/metadata", "TextDocument:text").to_pylist()[0][0]
    assert "alignment to the control clock" in doc
    assert "observation.image.third_view/video.mp4" in doc
    assert "steps without frame" in doc
