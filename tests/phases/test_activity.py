"""Tactile activity c_t and keyframe drops, hand-computed on small frame sequences."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from tacdata.errors import DecodeError, SourceError
from tacdata.phases.activity import combine_views, frame_difference, view_activity
from tacdata.sources.base import Frame
from tests.phases.conftest import flat_frames


def frames(
    values: Sequence[float], keys: Sequence[int] = (0,), shape: tuple[int, int] = (4, 6)
) -> list[Frame]:
    return [
        Frame(index=i, time_ns=None, image=img, keyframe=i in keys)
        for i, img in enumerate(flat_frames(values, shape))
    ]


def test_difference_is_the_float_mean_over_pixels_and_channels() -> None:
    rng = np.random.default_rng(0)
    a = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    b = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    ref = np.abs(a.astype(np.float64) - b.astype(np.float64)).mean()
    assert frame_difference(a, b) == pytest.approx(ref, rel=1e-12)
    assert frame_difference(a.astype(np.float32), b.astype(np.float32)) == pytest.approx(ref, rel=1e-6)


def test_views_are_averaged_for_t_at_least_lag() -> None:
    left = view_activity(frames([10, 20, 20, 50]), lag=1, stream="L")
    right = view_activity(frames([0, 0, 30, 30]), lag=1, stream="R")
    np.testing.assert_array_equal(left.diff[1:], [10, 0, 30])
    assert np.isnan(left.diff[0])
    act = combine_views([left, right], numeric_frames=4, lag=1, drop_keyframes=False)
    np.testing.assert_array_equal(act.c_t[1:], [5, 15, 15])
    assert act.kept.tolist() == [False, True, True, True]


def test_lag_5_differences_frames_five_apart() -> None:
    values = [0, 1, 2, 3, 4, 5, 6, 8, 10, 12]
    view = view_activity(frames(values), lag=5, stream="L")
    assert np.isnan(view.diff[:5]).all()
    np.testing.assert_array_equal(view.diff[5:], [5, 5, 6, 7, 8])


def test_keyframe_at_frame_0_and_at_gop_boundaries_drop_differences_into_and_out_of_them() -> None:
    view = view_activity(frames(range(10), keys=(0, 4, 8)), lag=1, stream="L")
    act = combine_views([view], numeric_frames=10, lag=1)
    assert np.flatnonzero(act.dropped).tolist() == [1, 4, 5, 8, 9]
    assert np.flatnonzero(act.kept).tolist() == [2, 3, 6, 7]
    assert act.keyframes == {"L": [0, 4, 8]}


def test_keyframe_window_at_lag_5() -> None:
    view = view_activity(frames(range(12), keys=(0, 8)), lag=5, stream="L")
    act = combine_views([view], numeric_frames=12, lag=5)
    # candidates 5..11; [t-5, t] holds keyframe 0 for t=5 and keyframe 8 for t=8..11
    assert np.flatnonzero(act.dropped).tolist() == [5, 8, 9, 10, 11]
    assert np.flatnonzero(act.kept).tolist() == [6, 7]


def test_keyframes_of_either_view_drop_a_frame() -> None:
    left = view_activity(frames(range(8), keys=(0, 3)), lag=1, stream="L")
    right = view_activity(frames(range(8), keys=(0, 6)), lag=1, stream="R")
    act = combine_views([left, right], numeric_frames=8, lag=1)
    assert np.flatnonzero(act.kept).tolist() == [2, 5]
    nodrop = combine_views([left, right], numeric_frames=8, lag=1, drop_keyframes=False)
    assert nodrop.kept.sum() == 7 and not nodrop.dropped.any()


def test_views_truncate_to_the_shortest_and_to_the_numeric_length() -> None:
    left = view_activity(frames([0, 2, 4, 6, 8, 10]), lag=1, stream="L")
    right = view_activity(frames([0, 4, 8, 12]), lag=1, stream="R")
    act = combine_views([left, right], numeric_frames=10, lag=1, drop_keyframes=False)
    assert act.frames == 4 and act.view_frames == {"L": 6, "R": 4}
    np.testing.assert_array_equal(act.c_t[1:], [3, 3, 3])
    assert combine_views([left, right], numeric_frames=3, lag=1).frames == 3


def test_a_resolution_change_inside_a_view_is_an_error() -> None:
    mixed = frames([0, 1]) + frames([2], keys=(), shape=(5, 6))
    with pytest.raises(DecodeError, match="frame 2 is 6x5 but the stream started at 6x4"):
        view_activity(mixed, lag=1, stream="L", episode="ep")


def test_no_views_is_an_error() -> None:
    with pytest.raises(SourceError, match="no tactile views to analyse"):
        combine_views([], numeric_frames=3, lag=1)


def test_episode_shorter_than_the_lag_has_no_candidates() -> None:
    view = view_activity(frames([1, 2]), lag=5, stream="L")
    act = combine_views([view], numeric_frames=2, lag=5)
    assert act.frames == 2 and not act.candidate.any() and not act.kept.any()
