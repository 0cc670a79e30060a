"""Phase segmentation, rule by rule, on hand-computed width traces (mm)."""

from __future__ import annotations

import numpy as np
import pytest

from tacdata.errors import TacdataError
from tacdata.phases import Phase, PhaseOptions
from tacdata.phases.segment import MovementKind, filter_width, find_movements, label_phases, segment
from tacdata.synth import PRESETS
from tacdata.synth.gripper import make_profile

OPTS = PhaseOptions()
A, T, S, P, B, N = (
    Phase.APPROACH,
    Phase.TRANSITION,
    Phase.SUSTAINED,
    Phase.POST_CONTACT,
    Phase.BETWEEN,
    Phase.NONE,
)


def trace(*parts: tuple[str, float, int]) -> np.ndarray:
    """Build a width trace: ("flat", width, frames) or ("ramp", target, frames)."""
    values: list[float] = []
    for kind, value, frames in parts:
        if kind == "flat":
            values += [float(value)] * frames
        else:
            start = values[-1]
            values += [start + (value - start) * (i + 1) / frames for i in range(frames)]
    return np.asarray(values)


def grasp(hold: int, *, before: int = 20, after: int = 20) -> np.ndarray:
    """Open at 80 mm, close to 20 mm in 6 frames, hold, open in 6 frames, stay open."""
    return trace(
        ("flat", 80, before), ("ramp", 20, 6), ("flat", 20, hold), ("ramp", 80, 6), ("flat", 80, after)
    )


def test_median_pads_edges_with_first_and_last_value() -> None:
    got = filter_width(np.array([5.0, 0, 0, 9, 9, 9, 1]), 5)
    # zero padding would give 0 at t=0; reflection would give 0 there too
    np.testing.assert_array_equal(got, [5, 5, 5, 9, 9, 9, 1])
    np.testing.assert_array_equal(filter_width(np.array([3.0, 1.0]), 1), [3.0, 1.0])


def test_speed_exactly_at_threshold_is_not_movement() -> None:
    # 1 mm per frame at 10 fps is exactly 10 mm/s: not above the threshold
    w = trace(("flat", 50, 10), ("ramp", 40, 10), ("flat", 40, 10))
    assert find_movements(filter_width(w, 5), fps=10, options=OPTS) == []
    moves = find_movements(filter_width(w, 5), fps=10.5, options=OPTS)
    assert [(m.start, m.end, m.kind) for m in moves] == [(10, 19, MovementKind.CLOSING)]


def test_movement_of_exactly_3_mm_is_discarded() -> None:
    w = trace(("flat", 50, 20), ("ramp", 47, 3), ("flat", 47, 20))
    (move,) = find_movements(filter_width(w, 5), fps=30, options=OPTS)
    assert (move.start, move.end, move.net_mm, move.kind) == (20, 22, -3.0, MovementKind.DISCARDED)
    w = trace(("flat", 50, 20), ("ramp", 46.99, 3), ("flat", 46.99, 20))
    (move,) = find_movements(filter_width(w, 5), fps=30, options=OPTS)
    assert move.kind is MovementKind.CLOSING
    w = trace(("flat", 50, 20), ("ramp", 53.01, 3), ("flat", 53.01, 20))
    (move,) = find_movements(filter_width(w, 5), fps=30, options=OPTS)
    assert move.kind is MovementKind.OPENING


def test_net_travel_is_measured_from_the_frame_before_the_movement() -> None:
    w = grasp(30)
    moves = find_movements(filter_width(w, 5), fps=30, options=OPTS)
    assert [(m.start, m.end, m.net_mm) for m in moves] == [(20, 25, -60.0), (56, 61, 60.0)]


def test_hold_of_14_frames_is_discarded_and_15_kept() -> None:
    short = segment(grasp(14), fps=30, options=OPTS)
    assert short.holds == () and short.short_holds == ((26, 40),)
    assert (short.phase == N).all()
    kept = segment(grasp(15), fps=30, options=OPTS)
    assert kept.holds == ((26, 41),)
    assert segment(grasp(14), fps=30, options=PhaseOptions(min_hold_frames=14)).holds == ((26, 40),)


def test_labels_of_one_hold() -> None:
    seg = segment(grasp(40), fps=30, options=OPTS)
    (s, e) = seg.holds[0]
    assert (s, e) == (26, 66)
    expected = np.full(len(seg.phase), P, dtype=np.int8)
    expected[:s] = A
    expected[s:e] = S
    expected[s - 8 : s + 8] = T
    expected[e - 8 : e + 8] = T
    np.testing.assert_array_equal(seg.phase, expected)
    assert (seg.phase == T).sum() == 32


def test_overlapping_windows_leave_no_sustained_frames() -> None:
    seg = segment(grasp(15), fps=30, options=OPTS)
    s, e = seg.holds[0]
    # [s-8, s+8) and [e-8, e+8) overlap at s+7 = e-8
    assert s + 8 > e - 8
    labels = seg.phase
    assert (labels[: s - 8] == A).all()
    assert (labels[s - 8 : e + 8] == T).all()
    assert (labels[e + 8 :] == P).all()
    assert not (labels == S).any()


def test_windows_are_clipped_at_the_episode_ends() -> None:
    # closing at frames 1-2, hold from 3; opening ends at the last frame
    w = trace(("flat", 80, 1), ("ramp", 20, 2), ("flat", 20, 30), ("ramp", 80, 3))
    seg = segment(w, fps=30, options=PhaseOptions(median_window=1))
    assert seg.holds == ((3, 33),)
    n = len(w)
    assert n == 36
    expected = np.full(n, S, dtype=np.int8)
    expected[0:11] = T  # [3-8, 3+8) clipped to 0
    expected[25:n] = T  # [33-8, 33+8) clipped to n
    np.testing.assert_array_equal(seg.phase, expected)
    assert label_phases(5, [(1, 4)], window=8).tolist() == [T] * 5


def test_episode_without_hold() -> None:
    for w in (np.full(50, 60.0), trace(("flat", 80, 10), ("ramp", 20, 5), ("flat", 20, 40))):
        seg = segment(w, fps=30, options=OPTS)
        assert seg.holds == ()
        assert (seg.phase == N).all()


def test_staircase_pause_is_not_a_hold() -> None:
    # two closing steps with a 20-frame pause (longer than a minimum hold) between them
    w = trace(
        ("flat", 80, 20),
        ("ramp", 50, 4),
        ("flat", 50, 20),
        ("ramp", 20, 4),
        ("flat", 20, 40),
        ("ramp", 80, 6),
        ("flat", 80, 20),
    )
    seg = segment(w, fps=30, options=OPTS)
    kinds = [m.kind for m in seg.movements]
    assert kinds == [MovementKind.CLOSING, MovementKind.CLOSING, MovementKind.OPENING]
    assert seg.holds == ((48, 88),)
    assert (seg.phase[:40] == A).all()  # the pause is approach


def test_partial_reopening_separates_two_holds_with_between() -> None:
    w = trace(
        ("flat", 80, 20),
        ("ramp", 40, 4),
        ("flat", 40, 30),
        ("ramp", 55, 3),  # partial reopening: an opening, not a hold
        ("flat", 55, 40),
        ("ramp", 35, 4),
        ("flat", 35, 30),
        ("ramp", 80, 5),
        ("flat", 80, 20),
    )
    seg = segment(w, fps=30, options=OPTS)
    assert seg.holds == ((24, 54), (101, 131))
    between = np.flatnonzero(seg.phase == B)
    assert between[0] == 54 + 8 and between[-1] == 101 - 9
    assert (seg.phase[54 + 8 : 101 - 8] == B).all()


def test_small_regrasp_inside_a_hold_is_discarded() -> None:
    w = trace(
        ("flat", 80, 20),
        ("ramp", 20, 6),
        ("flat", 20, 20),
        ("ramp", 18.5, 1),
        ("flat", 18.5, 20),
        ("ramp", 80, 6),
        ("flat", 80, 20),
    )
    seg = segment(w, fps=30, options=OPTS)
    assert [m.kind for m in seg.movements] == [
        MovementKind.CLOSING,
        MovementKind.DISCARDED,
        MovementKind.OPENING,
    ]
    assert seg.holds == ((26, 67),)


@pytest.mark.parametrize("task", sorted(PRESETS))
def test_recovers_every_synthetic_hold_exactly(task: str) -> None:
    """Width traces of the synthetic rig (staircases, regrasps, partial reopenings)."""
    for seed in range(40):
        rng = np.random.default_rng([seed, 11])
        profile = make_profile(PRESETS[task], fps=30, rng=rng)
        seg = segment(profile.width_mm, fps=30, options=OPTS)
        assert list(seg.holds) == profile.holds, (task, seed)
        for p0, _p1 in profile.staircase_pauses:
            assert not any(s <= p0 < e for s, e in seg.holds)
        for r0, r1 in profile.partial_reopens:
            assert not any(s < r1 and r0 < e for s, e in seg.holds)


def test_invalid_options_say_what_is_wrong() -> None:
    with pytest.raises(TacdataError, match="median_window must be an odd number of frames >= 1, got 4"):
        PhaseOptions(median_window=4)
    with pytest.raises(TacdataError, match="lag must be at least 1 frame, got 0"):
        PhaseOptions(lag=0)
