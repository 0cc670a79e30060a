"""Stage-2 samples: offsets, tactile views at them, masks and the write-back replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.video_utils import decode_video_frames

from tacdata.canvas import Fit, TileKind, fit_image
from tacdata.errors import DatasetError, TacdataError
from tacdata.train import DatasetIndex, Stage2Dataset, WriteBackDelay


@pytest.fixture(scope="module")
def index(train_dataset: Path) -> DatasetIndex:
    return DatasetIndex.open(train_dataset)


def _lerobot_frames(index: DatasetIndex, key: str, ep: int, rows: np.ndarray) -> np.ndarray:
    """LeRobot's own decode of feature ``key`` at episode rows, as ``(N, H, W, 3)`` uint8."""
    info = index.episodes[ep]
    path, from_ts = info.videos[key]
    times = [from_ts + float(index.timestamp[info.start + r]) for r in rows]
    frames = decode_video_frames(path, times, 1e-4, "pyav")
    return (frames * 255).round().to(torch.uint8).permute(0, 2, 3, 1).numpy()


def test_shapes_masks_and_offsets_within_bounds(train_dataset: Path, index: DatasetIndex) -> None:
    ds = Stage2Dataset(train_dataset, index=index, progress=False)
    assert ds.tactile_source == "canvas"  # the default: the canvas tiles, already decoded
    assert Stage2Dataset(train_dataset, index=index, tactile_source="auto").tactile_source == "features"
    for i in (0, 100, index.episodes[0].length - 3, len(ds) - 1):
        s = ds[i]
        ep, t = ds.locate(i)
        m = s["tactile_offset"]
        assert s["tactile_now"].shape == (4, 2, 1, 128, 128) and s["tactile_now"].dtype == torch.float32
        assert s["tactile"].shape == (13, 2, 1, 128, 128) and s["tactile_mode"] == "stress"
        assert m.shape == (4,) and m.dtype == torch.int64
        assert (m >= 0).all() and (m < min(48, ep.length - t)).all()
        steps = torch.arange(48)
        assert torch.equal(s["executed_mask"], steps[None] < m[:, None])
        assert torch.equal(s["loss_mask"], (steps[None] >= m[:, None]) & ~s["actions_is_pad"][None])
        assert s["frames"].shape == (13, 3, 256, 640) and s["actions"].shape == (48, 8)
    near_end = ds[index.episodes[0].length - 1]  # one action left: every offset is 0
    assert near_end["tactile_offset"].tolist() == [0, 0, 0, 0]


def test_offsets_reproducible_from_the_seed(train_dataset: Path, index: DatasetIndex) -> None:
    a = Stage2Dataset(train_dataset, index=index, seed=5, tactile_source="canvas")
    b = Stage2Dataset(train_dataset, index=index, seed=5, tactile_source="canvas")
    c = Stage2Dataset(train_dataset, index=index, seed=6, tactile_source="canvas")
    draws = [a.offsets(i).tolist() for i in range(0, 600, 7)]
    assert draws == [b.offsets(i).tolist() for i in range(0, 600, 7)]
    assert draws != [c.offsets(i).tolist() for i in range(0, 600, 7)]
    assert a[42]["tactile_offset"].tolist() == a.offsets(42).tolist() == b[42]["tactile_offset"].tolist()
    a.set_epoch(1)
    assert [a.offsets(i).tolist() for i in range(0, 600, 7)] != draws
    every = np.concatenate([b.offsets(i) for i in range(300)])
    assert every.min() == 0 and every.max() == 47  # the whole horizon is drawn


def test_tactile_views_equal_stored_tactile_frames(train_dataset: Path, index: DatasetIndex) -> None:
    ds = Stage2Dataset(train_dataset, index=index, tactile_source="features", tactile="raw")
    for i in (15, 500):
        s = ds[i]
        ep, t = ds.locate(i)
        rows = t + s["tactile_offset"].numpy()
        for v, key in enumerate(ds.tactile_keys):
            stored = _lerobot_frames(index, key, ep.index, rows)  # 120x160, stretched to 128x128
            expected = np.stack([fit_image(f, 128, 128, Fit.STRETCH) for f in stored])
            np.testing.assert_array_equal(s["tactile_now"][:, v].permute(0, 2, 3, 1).numpy(), expected)


def test_tactile_views_cropped_from_canvas(train_dataset: Path, index: DatasetIndex) -> None:
    ds = Stage2Dataset(train_dataset, index=index, tactile_source="canvas", seed=1, tactile="raw")
    tiles = index.layout.of_kind(TileKind.TACTILE) if index.layout else []
    s = ds[222]
    ep, t = ds.locate(222)
    canvas = _lerobot_frames(index, index.canvas_key, ep.index, t + s["tactile_offset"].numpy())
    for v, tile in enumerate(tiles):
        crop = canvas[:, tile.y : tile.y + tile.h, tile.x : tile.x + tile.w]
        np.testing.assert_array_equal(s["tactile_now"][:, v].permute(0, 2, 3, 1).numpy(), crop)
    stage1_frames = _lerobot_frames(index, index.canvas_key, ep.index, t + 4 * np.arange(13))
    np.testing.assert_array_equal(s["frames"].permute(0, 2, 3, 1).numpy(), stage1_frames)
    assert "tactile" not in s  # raw tiles: to_upstream crops them from the canvas
    current = Stage2Dataset(train_dataset, index=index, seed=1, tactile="raw", clip="current")[222]
    assert current["frames"].shape == (1, 3, 256, 640) and current["frames_is_pad"].tolist() == [False]
    assert torch.equal(current["frames"][0], s["frames"][0])
    assert torch.equal(current["tactile_now"], s["tactile_now"])


@pytest.mark.parametrize("source", ["canvas", "features"])
def test_maps_of_clip_and_offsets_are_those_of_their_own_rows(
    train_dataset: Path, index: DatasetIndex, source: str
) -> None:
    """One transform pass serves the clip and the offsets; each gets the maps of its own rows."""
    ds = Stage2Dataset(train_dataset, index=index, tactile_source=source, progress=False)  # type: ignore[arg-type]
    shared = 0
    for i in range(150, 400, 9):
        s = ds[i]
        ep, t = ds.locate(i)
        m = s["tactile_offset"].numpy()
        shared += int((m % 4 == 0).any())
        clip = np.minimum(t + 4 * np.arange(13), ep.length - 1)
        for key, rows in (("tactile", clip), ("tactile_now", t + m)):
            want = torch.from_numpy(np.stack(ds.tactile_views(ep, rows), axis=1)).permute(0, 1, 4, 2, 3)
            if key == "tactile_now":  # stored 120x160 views are stretched to 128x128 (canvas: as is)
                want = ds._fit_now(want)
            assert torch.equal(s[key], want)
    assert shared > 0  # some offsets landed on clip frames, whose maps were made once


def test_write_back_delay_replay(train_dataset: Path, index: DatasetIndex) -> None:
    ds = Stage2Dataset(train_dataset, index=index, tactile_source="canvas", write_back_delay=3)
    s = ds[60]
    m = s["tactile_offset"]
    assert torch.equal(s["writeback_offset"], torch.clamp(m + 3, max=48))
    steps = torch.arange(48)
    assert torch.equal(s["writeback_mask"], steps[None] >= (m + 3)[:, None])
    drawn = Stage2Dataset(train_dataset, index=index, tactile_source="canvas", write_back_delay=[0, 5])
    seen = set()
    for i in range(20):
        m, wb = drawn[i]["tactile_offset"], drawn[i]["writeback_offset"]
        d = torch.where(wb == m, 0, 5)
        assert torch.equal(wb, torch.clamp(m + d, max=48))
        seen |= set(d.tolist())
    assert seen == {0, 5}


def test_write_back_delay_tracker() -> None:
    delay = WriteBackDelay()
    assert delay.d == 2  # before any correction
    assert delay.replay([1, 0, 4] + [1] * 10) == [2, 1, 1, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4]
    assert delay.d == 1  # the 4 left the 10-correction window
    with pytest.raises(TacdataError, match="latency -1 steps must be >= 0"):
        delay.record(-1)


def test_bad_stage2_options(train_dataset: Path, plain_dataset: Path, index: DatasetIndex) -> None:
    with pytest.raises(DatasetError, match="offsets_per_chunk=0 must be >= 1"):
        Stage2Dataset(train_dataset, index=index, offsets_per_chunk=0)
    with pytest.raises(DatasetError, match="write_back_delay=-1 must be one or more integers >= 0"):
        Stage2Dataset(train_dataset, index=index, write_back_delay=-1)
    with pytest.raises(DatasetError, match="tactile_source='nope' must be 'canvas' or 'features'"):
        Stage2Dataset(train_dataset, index=index, tactile_source="nope")  # type: ignore[arg-type]
    with pytest.raises(DatasetError, match="the canvas layout has no tactile tiles"):
        Stage2Dataset(plain_dataset, tactile_source="canvas", progress=False)
