"""A dataset episode logged to .rrd: segments of shared videos, numeric features, documents."""

from __future__ import annotations

import io
from pathlib import Path

import av
import numpy as np
import pytest
import rerun as rr

from tacdata.errors import DatasetError
from tacdata.video import iter_decoded
from tacdata.view import VideoMethod, view
from tacdata.view.dataset import DatasetSource

from .conftest import Dataset, blobs, read_column, read_static, scalars


@pytest.fixture(scope="module")
def second_episode(view_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """Episode 1: its canvas and visual videos start mid-file, its tactile videos in a new file."""
    out = tmp_path_factory.mktemp("view ds") / "ep1.rrd"
    (log,) = view(view_dataset.root, [1], save=out)
    return out, log


def _video_file(root: Path, key: str, index: int) -> tuple[Path, float]:
    src = DatasetSource(root)
    row = src.dataset.episode(index).row
    path = root / src.info["video_path"].format(
        video_key=key,
        chunk_index=row[f"videos/{key}/chunk_index"],
        file_index=row[f"videos/{key}/file_index"],
    )
    return path, float(row[f"videos/{key}/from_timestamp"])


def test_every_video_feature_has_one_sample_per_frame(view_dataset: Dataset, second_episode) -> None:
    rrd, log = second_episode
    n = len(view_dataset.readers[1].read_table("observation.state.joint_position"))
    assert log.frames == n
    methods = {v.entity: v.method for v in log.videos}
    assert methods["canvas"] is VideoMethod.ASSET  # AV1: rerun's VideoStream has no AV1 in 0.26
    assert methods["tactile/left_wrist_left_tactile"] is VideoMethod.STREAM  # copied HEVC
    for video in log.videos:
        component = (
            "VideoStream:sample" if video.method is VideoMethod.STREAM else "VideoFrameReference:timestamp"
        )
        index, values = read_column(rrd, video.entity, component)
        assert len(values) == n, video.entity
        np.testing.assert_array_equal(index, np.arange(n))


def test_canvas_references_pick_the_episodes_frames_from_the_shared_file(
    view_dataset: Dataset, second_episode
) -> None:
    rrd, log = second_episode
    path, start_s = _video_file(view_dataset.root, "observation.images.canvas", 1)
    assert start_s > 0, "episode 1 starts inside a file shared with episode 0"
    first = round(start_s * 30)
    source = [f.image for f in iter_decoded(path)][first : first + log.frames]
    _, refs = read_column(rrd, "canvas", "VideoFrameReference:timestamp")
    refs_ns = np.concatenate(refs.to_pylist())
    blob = blobs(read_static(rrd, "canvas", "AssetVideo:blob"))[0]
    with av.open(io.BytesIO(blob)) as container:
        vs = container.streams.video[0]
        frames = {
            round(float(f.pts * vs.time_base) * 1e9): f.to_ndarray(format="rgb24")
            for f in container.decode(vs)
        }
    for k in (0, 1, log.frames // 2, log.frames - 1):
        key = min(frames, key=lambda t: abs(t - refs_ns[k]))
        assert abs(key - refs_ns[k]) < 1e6
        np.testing.assert_array_equal(frames[key], source[k])


def test_copied_tactile_packets_decode(view_dataset: Dataset, second_episode) -> None:
    rrd, log = second_episode
    path, start_s = _video_file(view_dataset.root, "observation.images.left_wrist_left_tactile", 1)
    first = round(start_s * 30)
    source = [f.image for f in iter_decoded(path)][first : first + log.frames]
    _, samples = read_column(rrd, "tactile/left_wrist_left_tactile", "VideoStream:sample")
    ctx = av.CodecContext.create("hevc", "r")
    decoded = []
    for sample in [*blobs(samples), None]:
        decoded += [f.to_ndarray(format="rgb24") for f in ctx.decode(av.Packet(sample) if sample else None)]
    assert len(decoded) == log.frames
    np.testing.assert_array_equal(decoded[0], source[0])
    np.testing.assert_array_equal(decoded[-1], source[-1])


def test_scalars_equal_the_datasets(view_dataset: Dataset, second_episode) -> None:
    rrd, _ = second_episode
    data = DatasetSource(view_dataset.root).frames(1)
    state = np.stack(data["observation.state"].to_numpy()).astype(np.float64)
    action = np.stack(data["action"].to_numpy()).astype(np.float64)
    _, width = read_column(rrd, "plots/gripper/width_mm", "Scalars:scalars")
    np.testing.assert_allclose(scalars(width)[:, 0], state[:, 7] * 1000.0)
    _, joints = read_column(rrd, "plots/joints/observation.state", "Scalars:scalars")
    np.testing.assert_allclose(scalars(joints), state[:, :7])
    _, commands = read_column(rrd, "plots/joints/action", "Scalars:scalars")
    np.testing.assert_allclose(scalars(commands), action[:, :7])


def test_documents_carry_task_provenance_and_alignment(view_dataset: Dataset, second_episode) -> None:
    rrd, _ = second_episode
    reader = view_dataset.readers[1]
    assert (
        read_static(rrd, "episode/task", "TextDocument:text").to_pylist()[0][0]
        == reader.metadata()["language_instruction"]
    )
    doc = read_static(rrd, "episode/metadata", "TextDocument:text").to_pylist()[0][0]
    assert reader.episode_id in doc
    assert "alignment report" in doc and "observation.image.third_view/video.mp4" in doc


def test_phases_come_from_the_raw_source(second_episode) -> None:
    rrd, log = second_episode
    entities = {c.entity_path for c in rr.dataframe.load_recording(rrd).schema().component_columns()}
    assert "/plots/tactile/c_t" in entities
    assert any(n.startswith("phases: 1 holds") for n in log.notes)


def test_dataset_episode_out_of_range(view_dataset: Dataset, tmp_path: Path) -> None:
    with pytest.raises(
        DatasetError, match=r"episode 5 does not exist; the dataset has 2 episodes \(episode_index 0-1\)"
    ):
        view(view_dataset.root, [5], save=tmp_path / "x.rrd")


def test_unfinalised_dataset_is_reported(tmp_path: Path) -> None:
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "info.json").write_text('{"codebase_version": "v3.0", "fps": 30, "features": {}}')
    with pytest.raises(DatasetError, match="was not finalised"):
        view(tmp_path, [0], save=tmp_path / "x.rrd")
