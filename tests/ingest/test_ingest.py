"""End-to-end ingest: the dataset loads in LeRobot, tiles decode back to their sources."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import pyarrow.parquet as pq

from tacdata.canvas import TileKind, crop_tile, fit_image, load_layout
from tacdata.dataset import TacdataDataset
from tacdata.ingest import IngestResult
from tacdata.schema import default_schema
from tacdata.sources.folder import FolderEpisode
from tacdata.video.decode import iter_decoded


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("tacdata/test", root=root, video_backend="pyav")


def test_dataset_loads_with_expected_features(full_dataset: tuple[Path, IngestResult]) -> None:
    out, result = full_dataset
    assert result.ok and len(result.written) == 3 and not result.skipped
    ds = _load(out)
    assert ds.num_episodes == 3 and ds.num_frames == result.frames
    feats = ds.meta.features
    assert feats["observation.images.canvas"]["shape"] == (256, 640, 3)
    assert feats["observation.state"]["shape"] == (8,)
    assert feats["action"]["shape"] == (8,)
    assert feats["observation.state.eef_pose"]["shape"] == (10,)
    assert feats["actions.eef_pose"]["shape"] == (10,)
    assert feats["observation.state"]["names"][-1] == "gripper"
    tactile = [k for k in feats if k.startswith("observation.images.") and "tactile" in k]
    assert tactile == [
        "observation.images.left_wrist_left_tactile",
        "observation.images.left_wrist_right_tactile",
    ]
    assert ds.meta.robot_type == "flexiv_rizon4" and ds.fps == 30
    item = ds[10]
    assert tuple(item["observation.images.canvas"].shape) == (3, 256, 640)
    assert item["task"] == "Pick up the plug and insert it into the power strip."


def test_action_is_next_state_and_gripper_scaled(
    full_dataset: tuple[Path, IngestResult], plug_session: Path
) -> None:
    out, _ = full_dataset
    table = pq.read_table(sorted((out / "data").glob("*/*.parquet"))[0]).to_pandas()
    ep0 = table[table.episode_index == 0]
    state = np.stack(ep0["observation.state"].to_numpy())
    action = np.stack(ep0["action"].to_numpy())
    np.testing.assert_allclose(action[:-1], state[1:])
    np.testing.assert_allclose(action[-1], state[-1])
    reader = FolderEpisode(sorted(plug_session.glob("*/*/episode_*"))[0], root=plug_session)
    raw = reader.read_table("actions.eef_pose").columns["gripper.pos"]
    eef = np.stack(ep0["actions.eef_pose"].to_numpy())
    np.testing.assert_allclose(eef[:, -1], raw * 0.1, rtol=1e-6)
    np.testing.assert_allclose(np.diff(ep0["timestamp"].to_numpy()), 1 / 30, atol=1e-5)


def test_canvas_tiles_decode_to_their_sources(
    full_dataset: tuple[Path, IngestResult], plug_session: Path
) -> None:
    out, _ = full_dataset
    layout = load_layout(out)
    assert layout.to_dict() == default_schema().canvas_layout.to_dict()
    dataset = TacdataDataset.open(out)
    prov = dataset.provenance(dataset.episode(0))
    assert prov is not None
    reader = FolderEpisode(Path(prov.source_root), root=plug_session)
    ds = _load(out)
    frame = ds[0]["observation.images.canvas"].numpy().transpose(1, 2, 0)
    canvas = (frame * 255).round().astype(np.uint8)
    for tile in layout.tiles:
        source = next(iter(reader.iter_frames(tile.source))).image
        want = fit_image(source, tile.w, tile.h, tile.fit).astype(float)
        got = crop_tile(canvas, tile).astype(float)
        assert np.abs(got - want).mean() < 8.0, tile.name  # lossy AV1 at crf 30
    assert {t.kind for t in layout.tiles} == {TileKind.VISUAL, TileKind.TACTILE}


def test_tactile_copy_keeps_source_bitstream(full_dataset: tuple[Path, IngestResult]) -> None:
    out, _ = full_dataset
    dataset = TacdataDataset.open(out)
    assert dataset.canvas_key == "observation.images.canvas"
    vf = {k: v.describe() for k, v in dataset.videos.items()}
    assert vf["observation.images.canvas"] == {
        "kind": "canvas",
        "source": "canvas",
        "codec": "libsvtav1",
        "gop": 2,
        "crf": 30,
        "pix_fmt": "yuv420p",
        "mode": "encode",
    }
    assert vf["observation.images.left_wrist_left_tactile"]["mode"] == "copy"
    for ep in dataset.episodes:
        prov = dataset.provenance(ep)
        assert prov is not None
        assert prov.video_modes["observation.images.left_wrist_left_tactile"] == "copy"
        assert prov.files[0].size > 0 and len(prov.files[0].sha256) == 64
        assert prov.alignment.streams["left_wrist_left_tactile"].held == 0
    video = next((out / "videos" / "observation.images.left_wrist_left_tactile").glob("*/*.mp4"))
    with av.open(str(video)) as c:
        assert c.streams.video[0].codec_context.name == "hevc"
    keys = [f.index for f in iter_decoded(video) if f.keyframe]
    # source GOP is 120 (x265); the canvas would have a keyframe every 2 frames
    assert keys[:2] == [0, 120]


def test_alignment_report_counts_dropped_frames(
    full_dataset: tuple[Path, IngestResult], plug_session: Path
) -> None:
    out, _ = full_dataset
    truth = json.loads((plug_session / "ground_truth.json").read_text())["episodes"]
    dataset = TacdataDataset.open(out)
    for ep in dataset.episodes:
        prov = dataset.provenance(ep)
        assert prov is not None
        t = truth[prov.source_id]
        for cam, report in prov.alignment.streams.items():
            assert report.method == "timestamps"
            assert report.matched + report.held == ep.length == t["frames"]
            assert report.frames == t["frames"] - len(t["dropped_frames"][cam])
            assert report.held >= len(t["dropped_frames"][cam]) - report.dropped
            assert report.max_offset_ms <= 1000 / 30 / 2


def test_rerun_skips_ingested_episodes(full_dataset: tuple[Path, IngestResult], plug_session: Path) -> None:
    from tacdata.ingest import ingest
    from tests.ingest.conftest import FULL

    out, _ = full_dataset
    before = (out / "meta" / "info.json").read_bytes()
    result = ingest([plug_session], schema=default_schema(), out=out, options=FULL)
    assert result.written == [] and len(result.skipped) == 3
    assert (out / "meta" / "info.json").read_bytes() == before


def test_decoder_scaled_canvas_matches_opencv_resize(episode_copy: Path, tmp_path: Path) -> None:
    """Canvas-only ingest scales views in FFmpeg; the tiles agree with OpenCV's resize."""
    from tacdata.ingest import ingest

    canvases = {}
    for scaling in (True, False):
        out = tmp_path / f"scaling {scaling}"
        result = ingest([episode_copy], schema=default_schema(), out=out, workers=1, decoder_scaling=scaling)
        assert result.ok
        ds = _load(out)
        canvases[scaling] = [
            (ds[i]["observation.images.canvas"].numpy().transpose(1, 2, 0) * 255).round() for i in (0, 40)
        ]
    reader = FolderEpisode(episode_copy)
    layout = load_layout(tmp_path / "scaling True")
    for tile in layout.tiles:
        source = next(iter(reader.iter_frames(tile.source))).image
        want = fit_image(source, tile.w, tile.h, tile.fit).astype(float)
        scaled, resized = (crop_tile(canvases[s][0], tile) for s in (True, False))
        assert np.abs(scaled - want).mean() < 8.0, tile.name  # lossy AV1 at crf 30
        assert np.abs(scaled - resized).mean() < 3.0, tile.name
    assert np.abs(canvases[True][1] - canvases[False][1]).mean() < 3.0
