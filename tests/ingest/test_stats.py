"""The stats sample mirrors LeRobot's, and reduces to what LeRobot's own path computes."""

from __future__ import annotations

import numpy as np
import pytest

from tacdata.ingest.stats import VideoSampler, reduce_video_stats, sample_indices


@pytest.mark.parametrize("n", [1, 7, 99, 100, 101, 499, 1000, 5000, 18000])
def test_sample_indices_match_lerobot(n: int) -> None:
    from lerobot.datasets import compute_stats

    assert sample_indices(n) == compute_stats.sample_indices(n)


@pytest.mark.parametrize("shape", [(96, 128), (256, 640), (480, 640), (720, 960)])
def test_stats_equal_lerobot_compute_episode_stats(shape: tuple[int, int]) -> None:
    from lerobot.datasets.compute_stats import auto_downsample_height_width, get_feature_stats

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, size=(120, *shape, 3), dtype=np.uint8)
    sampler = VideoSampler(len(frames))
    for t, f in enumerate(frames):
        sampler.add(t, f)
    ours = reduce_video_stats(sampler.samples)
    picked = np.stack(
        [auto_downsample_height_width(frames[i].transpose(2, 0, 1)) for i in sample_indices(120)]
    )
    ref = get_feature_stats(picked, axis=(0, 2, 3), keepdims=True)
    assert set(ours) == set(ref)
    np.testing.assert_allclose(ours["mean"], np.squeeze(ref["mean"] / 255.0, axis=0))
    assert ours["mean"].shape == (3, 1, 1)
