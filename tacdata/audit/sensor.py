"""Sensor health from a view's own differences: frozen (identical frames repeated) and dead
(no response above its noise floor at any contact); and an episode without contact."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tacdata.phases.segment import Phase

__all__ = ["contact_imprints", "contact_levels", "is_dead", "longest_repeat", "shift_labels"]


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


def contact_imprints(thumbnails: np.ndarray, holds: Sequence[tuple[int, int]], *, before: int) -> list[float]:
    """How much each hold changes the view's image beyond what the codec alone changes (8-bit
    levels): the median over the hold's later three quarters of the mean absolute difference
    to a reference frame ``before + 1`` frames before the hold, minus the same median over the
    frames before that reference.

    A live gel carries the object's imprint through a hold; a dead view shows the same image
    in and out of contact, and what differs (the encoder refining a still image between
    keyframes) differs as much before the hold. Frames are the coarse thumbnails, so this
    costs nothing beside the decode; skipping the first quarter leaves room for a delay.
    """
    n = len(thumbnails)
    out = []
    for s, e in holds:
        ref = max(0, s - before - 1)
        inside = np.arange(min(n, s + (e - s) // 4), min(n, e))
        if n == 0 or not len(inside) or ref < 1:
            continue
        base = thumbnails[ref].astype(np.int16)

        def change(frames: np.ndarray, base: np.ndarray = base) -> float:
            diff = np.abs(thumbnails[frames].astype(np.int16) - base).mean(axis=(1, 2, 3))
            return float(np.median(diff))

        out.append(change(inside) - change(np.arange(ref)))
    return out


def is_dead(imprints: Sequence[float], *, dead_level: float) -> bool:
    """Whether a view with holds stays at its own noise floor through every one of them: no
    hold changes its image by ``dead_level`` or more (:func:`contact_imprints`)."""
    return bool(imprints) and max(imprints) < dead_level
