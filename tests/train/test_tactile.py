"""Tactile maps equal upstream's formulas, written out here, on real decoded tiles and views;
forked DataLoader workers give the same maps.

The reference decodes with LeRobot's own pyav path, computes grey, median baseline and
99th-percentile noise floor with numpy and blurs with OpenCV's ``GaussianBlur`` (what upstream
calls), frame by frame in this process.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from tacdata.errors import DatasetError
from tacdata.train import DatasetIndex, Stage1Dataset, Stage2Dataset, TactileTransform, collate
from tacdata.train.decode import LeRobotFrameDecoder
from tacdata.train.index import EpisodeInfo
from tacdata.train.tactile import BaselineCache, gaussian_blur

from .conftest import FOREIGN_TACTILE, FOREIGN_VISUAL

WEIGHTS = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def _stress(frames: np.ndarray, first: np.ndarray, gain=10.0, margin=2.0, sigma=2.0) -> np.ndarray:  # type: ignore[no-untyped-def]
    base_gray = first.astype(np.float32) @ WEIGHTS
    baseline = np.median(base_gray, axis=0)
    noise = np.percentile(np.abs(base_gray - baseline), 99, axis=0)
    out = []
    for frame in frames:
        gray = frame.astype(np.float32) @ WEIGHTS
        cleaned = np.maximum(np.abs(gray - baseline) - noise - margin, 0.0).astype(np.float32)
        if sigma > 0:
            cleaned = cv2.GaussianBlur(cleaned, (0, 0), sigmaX=sigma, sigmaY=sigma)
        stress = np.clip(cleaned * gain / 255.0, 0.0, 1.0)
        out.append(np.repeat((stress * 2.0 - 1.0)[..., None], 3, axis=2))
    return np.stack(out)


def _residual(frames: np.ndarray, first: np.ndarray) -> np.ndarray:
    return np.clip((frames.astype(np.float32) - first[0].astype(np.float32)) / 255.0, -1.0, 1.0)


def _decode(ix: DatasetIndex, ep: EpisodeInfo, key: str, rows: np.ndarray) -> np.ndarray:
    path, from_ts = ep.videos[key]
    return LeRobotFrameDecoder().decode(path, (from_ts + ix.timestamp[ep.start + rows]).tolist())


@pytest.fixture(scope="module")
def index(train_dataset: Path) -> DatasetIndex:
    return DatasetIndex.open(train_dataset)


def test_canvas_tiles_match_the_formulas_in_both_episodes_of_a_shared_video(index: DatasetIndex) -> None:
    stress = Stage1Dataset(index.root, index=index, progress=False)
    residual = Stage1Dataset(index.root, index=index, stats=stress.stats, tactile="residual")
    tiles = [t for t in index.layout.tiles if t.kind == "tactile"]  # type: ignore[union-attr]
    second = index.episodes[1]
    assert second.videos[index.canvas_key][1] > 1.0  # not the file's first episode
    for ep in (index.episodes[0], second):
        # before, at and after contact; a row twice, as a padded clip's last frame repeats
        rows = np.array([0, 3, 14, 60, 115, 130, 200, ep.length - 1, ep.length - 1])
        canvas = _decode(index, ep, index.canvas_key, np.concatenate([np.arange(15), rows]))
        first, frames = canvas[:15], canvas[15:]
        got_s, got_r = stress.tactile_views(ep, rows), residual.tactile_views(ep, rows)
        for v, t in enumerate(tiles):
            tile = (slice(None), slice(t.y, t.y + t.h), slice(t.x, t.x + t.w))
            want = _stress(frames[tile], first[tile])
            assert (want == want[..., :1]).all()  # grey: upstream repeats one map to 3 channels
            np.testing.assert_allclose(got_s[v][..., 0], want[..., 0], atol=1e-5, rtol=0)
            np.testing.assert_allclose(got_r[v], _residual(frames[tile], first[tile]), atol=1e-5, rtol=0)
            assert want.max() > 0.5 and want.min() == -1.0  # the check sees contact and rest
        assert got_s[0].dtype == np.float32 and got_s[0].shape == (len(rows), 128, 128, 1)


def test_named_options_and_features_of_an_episode_starting_in_contact(foreign_dataset: Path) -> None:
    """A LeRobot-written dataset: the baseline frames of episode 0 are already in contact."""
    opts = TactileTransform(gain=4.0, margin=0.5, blur_sigma=1.5, baseline_frames=6)
    ds = Stage1Dataset(
        foreign_dataset,
        visual_keys=FOREIGN_VISUAL,
        tactile_keys=FOREIGN_TACTILE,
        tactile=opts,
        tactile_source="features",
        progress=False,
    )
    ix = ds.index
    for ep in ix.episodes.values():
        rows = np.array([0, 5, 17, ep.length - 1])
        got = ds.tactile_views(ep, rows)
        for v, key in enumerate(FOREIGN_TACTILE):
            first = _decode(ix, ep, key, np.arange(6))
            want = _stress(_decode(ix, ep, key, rows), first, gain=4.0, margin=0.5, sigma=1.5)
            np.testing.assert_allclose(got[v][..., 0], want[..., 0], atol=1e-5, rtol=0)
            assert got[v].shape == (4, 120, 160, 1)  # the view's own pixels, before any resize
    sample = ds[3]
    assert sample["frames"].shape == (13, 3, 256, 640)  # canvas composed from the camera features
    assert sample["tactile"].shape == (13, 2, 1, 120, 160)  # one grey channel per view


@pytest.mark.parametrize("shape", [(128, 128), (120, 160), (480, 640), (17, 23), (5, 40), (1, 30)])
def test_blur_equals_opencvs_gaussian_blur(shape: tuple[int, int]) -> None:
    """Two 1-D filter2D passes give upstream's GaussianBlur within float32 rounding, any sigma."""
    rng = np.random.default_rng(shape[0])
    sparse = np.maximum(rng.normal(-3.0, 3.0, shape) * 30.0, 0.0).astype(np.float32)  # like cleaned maps
    for sigma in (0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 6.2):
        want = cv2.GaussianBlur(sparse, (0, 0), sigmaX=sigma, sigmaY=sigma)
        got = gaussian_blur(sparse, sigma)
        assert np.abs(got - want).max() <= 2e-6 * np.abs(want).max(), sigma
        inplace = sparse.copy()
        assert gaussian_blur(inplace, sigma, dst=inplace) is inplace and np.array_equal(inplace, got)


def test_references_are_per_episode_and_bounded() -> None:
    entry = 2 * 128 * 128 * 4  # a stress reference of one 128x128 view: baseline and floor
    cache = BaselineCache(max_bytes=3 * entry)
    for ep in range(10):
        cache.get((ep, "canvas"), lambda: ((np.zeros((128, 128), np.float32),) * 2,))
    assert len(cache) == 3 and cache.misses == 10 and cache.nbytes == 3 * entry
    cache.get((9, "canvas"), lambda: pytest.fail("recomputed a cached reference"))
    with pytest.raises(DatasetError, match="tactile mode 'signed' must be one of stress, residual, raw"):
        TactileTransform(mode="signed")  # type: ignore[arg-type]


class _CollectingGarbage(torch.utils.data.Dataset[dict[str, Any]]):
    """Runs the garbage collector after every sample, so a forked worker frees at once whatever
    it dropped of its parent's state (an inherited video decoder freed there hangs the worker)."""

    def __init__(self, dataset: Stage2Dataset, picks: list[int]) -> None:
        self.dataset, self.picks = dataset, picks

    def __len__(self) -> int:
        return len(self.picks)

    def __getitem__(self, i: int) -> dict[str, Any]:
        sample = self.dataset[self.picks[i]]
        gc.collect()
        return sample


def test_forked_workers_give_the_single_process_maps(index: DatasetIndex) -> None:
    """The parent has used OpenCV's thread pool and decoded (open files, cached references)
    before ``DataLoader(num_workers=2)`` forks: workers neither hang nor give other maps."""
    ds = Stage2Dataset(index.root, index=index, tactile_source="canvas", progress=False)
    picks = [0, 40, 115, 130, len(ds) - 1, 200]
    threads = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        cv2.GaussianBlur(np.ones((1024, 1024), np.float32), (0, 0), 2.0)  # starts the pool
        want = [ds[i] for i in picks]
        loader = DataLoader(
            _CollectingGarbage(ds, picks),
            batch_size=2,
            num_workers=2,
            collate_fn=collate,
            multiprocessing_context="fork",
            timeout=120,  # a hung worker fails the test instead of stalling the suite
        )
        got = [s for batch in loader for s in _unbatch(batch)]
    finally:
        cv2.setNumThreads(threads)
    assert len(got) == len(want) and any(float(b["tactile"].max()) > 0.5 for b in want)  # contact seen
    for a, b in zip(got, want, strict=True):
        assert a["index"] == b["index"]
        for key in ("tactile", "tactile_now", "frames"):
            assert torch.equal(a[key], b[key]), key


def _unbatch(batch: dict[str, Any]) -> list[dict[str, Any]]:
    n = len(batch["index"])
    return [{k: v[i] for k, v in batch.items() if isinstance(v, torch.Tensor)} for i in range(n)]
