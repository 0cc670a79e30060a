"""The apparent delay of a tactile view behind the gripper: the onset of its activity at each
contact, relative to the hold start the gripper width gives.

The onset is the frame of the largest sustained step up in the view's lag-1 difference
``d_t`` near the hold start: the smaller of ``d`` at the frame and its median over the
``sustain_frames`` from it, minus the median over the ``sustain_frames`` before it. Medians
make one noisy spike (or a codec's rate-control update followed by skipped frames) no step
at all, and the largest step, not a fixed level, decides, so the estimate does not depend on
bitrate or imprint size. A view that never rises above its noise floor near any hold is dead
(:func:`tacdata.audit.sensor.is_dead`) and has no delay.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tacdata.audit.options import AuditOptions

__all__ = ["clean_differences", "hold_onsets", "onset_score", "step_up", "sustained_mean"]


def clean_differences(
    diff: np.ndarray, keyframe: np.ndarray, *, intra_only: bool, guard: int = 2
) -> np.ndarray:
    """Lag-1 differences with keyframe artifacts set to NaN: the difference into a keyframe and
    the ``guard`` after it (an encoder's quality refresh after a keyframe changes the next
    frames too; the Q2 protocol's rule drops one)."""
    out = np.array(diff, dtype=np.float64)
    if not intra_only and len(out):
        bad = keyframe.copy()
        for k in range(1, guard + 1):
            bad[k:] |= keyframe[:-k]
        out[bad] = np.nan
    return out


def onset_score(x: np.ndarray, t: int, frames: int) -> float:
    """How well ``t`` marks a sustained step up: ``min(x[t], median(x[t : t + frames]))`` minus
    ``median(x[t - frames : t])``. The ``min`` puts the onset on the first changed frame, not
    the one before it, and gives a lone spike followed by unchanged frames no score."""
    now = float(x[t])
    after = _median(x[t : t + frames])
    before = _median(x[max(0, t - frames) : t])
    if now != now or after != after or before != before:  # NaN
        return float("nan")
    return min(now, after) - before


def step_up(x: np.ndarray, t: int, frames: int) -> float:
    """``median(x[t : t + frames]) - median(x[t - frames : t])``, ignoring NaN (NaN if undefined)."""
    after = _median(x[t : t + frames])
    before = _median(x[max(0, t - frames) : t])
    return after - before


def _median(values: np.ndarray) -> float:
    """Median of the finite values of a few-element window (NaN if none); plain Python, as
    ``np.nanmedian``'s overhead dwarfs three numbers."""
    finite: list[float] = sorted(float(v) for v in values.tolist() if v == v)
    n = len(finite)
    if not n:
        return float("nan")
    return finite[n // 2] if n % 2 else (finite[n // 2 - 1] + finite[n // 2]) / 2


def sustained_mean(x: np.ndarray, frames: int) -> np.ndarray:
    """``mean(x[t : t + frames])`` for every ``t``, ignoring NaN (NaN where all are NaN)."""
    n = len(x)
    if frames <= 1 or n == 0:
        return x.copy()
    valid = np.isfinite(x)
    vals = np.where(valid, x, 0.0)
    cs = np.concatenate([[0.0], np.cumsum(vals)])
    cn = np.concatenate([[0], np.cumsum(valid)])
    t = np.arange(n)
    end = np.minimum(t + frames, n)
    count = cn[end] - cn[t]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, (cs[end] - cs[t]) / np.maximum(count, 1), np.nan)


def hold_onsets(
    diff: np.ndarray,
    phase: np.ndarray,
    holds: Sequence[tuple[int, int]],
    options: AuditOptions,
) -> list[int | None]:
    """Onset minus hold start (frames) of a view's activity at each hold; ``None`` where the
    view shows no step above its noise floor near that hold.

    The onset of hold ``(s, e)`` is searched in ``[s - onset_before_frames, s +
    onset_after_frames)``, clipped to the hold's end and to halfway from the previous hold.

    Args:
        diff: The view's lag-1 differences on the analysed frames, NaN where undefined or a
            keyframe artifact (:func:`clean_differences`).
        phase: Phase codes of the same frames.
        holds: Holds ``(s, e)`` of the episode.
        options: Search window, sustain length and noise-floor thresholds.
    """
    n = min(len(diff), len(phase))
    x = diff[:n]
    k = options.sustain_frames
    out: list[int | None] = []
    previous_end = 0
    for s, e in holds:
        lo = max(1, s - options.onset_before_frames, (previous_end + s) // 2)
        hi = min(n, s + options.onset_after_frames, e)
        previous_end = e
        steps = np.array([onset_score(x, t, k) for t in range(lo, hi)])
        if not len(steps) or not np.isfinite(steps).any():
            out.append(None)
            continue
        best = int(np.nanargmax(steps))
        out.append(best + lo - s if steps[best] > 0 else None)
    return out
