"""Alignment of frames onto control ticks: matches, holds, drops, limits and fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

from tacdata.align import align_frames, fixed_grid, match_rows
from tacdata.errors import AlignmentError

P = 33_333_333  # 30 Hz period in ns
TICKS = np.arange(100, dtype=np.int64) * P


def _align(frames: np.ndarray | None, **kw: object):
    args = {"n_ticks": 100, "n_frames": len(frames) if frames is not None else 100, "tolerance_ns": P // 2}
    args.update({"max_hold": 3, "stream": "cam", "episode": "ep"})
    args.update(kw)
    return align_frames(TICKS if "ticks" not in kw else kw.pop("ticks"), frames, **args)  # type: ignore[arg-type]


def test_one_to_one_with_jitter() -> None:
    jitter = np.random.default_rng(0).normal(0, 2e6, 100).astype(np.int64)
    a = _align(np.maximum.accumulate(TICKS + jitter))
    assert a.one_to_one and a.matched == 100 and a.held == 0 and a.dropped == 0
    assert 0 < a.max_offset_ms < 16.7


def test_dropped_frame_is_held() -> None:
    frames = np.delete(TICKS, [40, 41])
    a = _align(frames)
    assert (a.matched, a.held, a.dropped, a.max_hold_run) == (98, 2, 0, 2)
    assert list(a.source_index[39:43]) == [39, 39, 39, 40]
    assert not a.one_to_one


def test_duplicate_frame_for_one_tick_is_dropped() -> None:
    frames = np.sort(np.append(TICKS, TICKS[50] + 3_000_000))
    a = _align(frames)
    assert a.matched == 100 and a.dropped == 1 and a.frames == 101


def test_gap_beyond_hold_names_stream_and_time() -> None:
    frames = np.delete(TICKS, range(30, 35))
    with pytest.raises(AlignmentError, match=r"5 consecutive control ticks have no frame") as info:
        _align(frames)
    assert info.value.stream == "cam" and info.value.time_s == pytest.approx(1.0, abs=0.01)


def test_backwards_and_far_away_frames() -> None:
    frames = TICKS.copy()
    frames[10], frames[11] = frames[11], frames[10]
    with pytest.raises(AlignmentError, match=r"timestamps go backwards at row 12"):
        _align(frames)
    with pytest.raises(AlignmentError, match=r"no frame lies within 16\.7 ms"):
        _align(TICKS + 10 * 10**9)


def test_index_fallback_warns_on_length_mismatch() -> None:
    a = _align(None, n_frames=98)
    assert a.method == "index" and a.held == 2 and "98 frames for 100 ticks" in a.warnings[0]
    assert a.source_index[-1] == 97
    assert _align(None, n_frames=100).warnings == ()
    with pytest.raises(AlignmentError, match=r"padding exceeds alignment.max_hold=3"):
        _align(None, n_frames=90)
    with pytest.raises(AlignmentError, match=r"index fallback is off"):
        _align(None, index_fallback=False)


def test_rows_and_grid() -> None:
    assert len(fixed_grid(0, 99 * P, 30.0)) == 100
    rows = match_rows(TICKS, TICKS + 1_000_000, tolerance_ns=P // 2, stream="t")
    assert np.array_equal(rows, np.arange(100))
    with pytest.raises(AlignmentError, match=r"no row within 16\.7 ms of control tick 0"):
        match_rows(TICKS, TICKS + P, tolerance_ns=P // 2, stream="t")
