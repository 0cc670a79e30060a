"""Sensor health from a view's own differences: frozen (identical frames repeated) and dead
(no response above its noise floor at any contact); and an episode without contact."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tacdata.audit.delay import sustained_mean
from tacdata.phases.segment import Phase

__all__ = ["contact_levels", "is_dead", "longest_repeat", "shift_labels"]


def longest_repeat(diff: np.ndarray, keyframe: np.ndarray) -> int:
    """Longest run of frames identical to the one before (``d_t == 0`` exactly), in frames.

    The difference into a keyframe neither breaks nor ends a run: re-coding a frozen image as
    a keyframe changes its pixels slightly, not what the sensor delivered.
    """
    same = (diff == 0.0) | keyframe
    same[: min(1, len(same))] = False
    best = run = 0
    for value in same.tolist():
        run = run + 1 if value else 0
        best = max(best, run)
    return best


def shift_labels(phase: np.ndarray, shift: int) -> np.ndarray:
    """Labels moved ``shift`` frames later (earlier when negative), edges padded with the end label."""
    n = len(phase)
    if shift == 0 or n == 0:
        return phase
    index = np.clip(np.arange(n) - shift, 0, n - 1)
    return phase[index]


def contact_levels(
    c_t: np.ndarray, kept: np.ndarray, phase: np.ndarray, *, shift: int = 0
) -> tuple[float | None, float | None]:
    """Mean ``c_t`` over kept transition frames and over kept approach frames (``None`` if none).

    ``shift`` moves the phase labels later by that many frames (the episode's measured tactile
    delay), so a late sensor's contact is still counted as contact.
    """
    phase = shift_labels(phase, shift)

    def level(p: Phase) -> float | None:
        mask = kept & (phase == p)
        return float(c_t[mask].mean()) if mask.any() else None

    return level(Phase.TRANSITION), level(Phase.APPROACH)


def is_dead(
    diff: np.ndarray,
    phase: np.ndarray,
    holds: Sequence[tuple[int, int]],
    *,
    before: int,
    after: int,
    sustain: int,
    min_rise_levels: float,
) -> bool:
    """Whether a view with holds stays at its own noise floor through every one of them.

    Near each hold boundary ``b`` (frames ``[b - before, b + after)``, wide enough for a
    delayed sensor) the view's sustained activity (mean of ``sustain`` clean lag-1
    differences) must rise ``min_rise_levels`` above its median before contact somewhere;
    a live gel does at every contact and release, a dead one nowhere.
    """
    n = min(len(diff), len(phase))
    if not holds or n == 0:
        return False
    x, p = diff[:n], phase[:n]
    finite = np.isfinite(x)
    reference = finite & (p == Phase.APPROACH)
    if reference.sum() < 5:
        reference = finite & (p != Phase.TRANSITION) & (p != Phase.SUSTAINED)
    floor = float(np.median(x[reference])) if reference.any() else 0.0
    smooth = sustained_mean(x, sustain)
    for s, e in holds:
        for b in (s, e):
            window = smooth[max(0, b - before) : min(n, b + after)]
            if np.isfinite(window).any() and float(np.nanmax(window)) - floor >= min_rise_levels:
                return False
    return True
