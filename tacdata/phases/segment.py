"""Execution phases from the measured gripper width alone (the Q2 protocol, to the letter).

Median filter, movement frames by finger speed, closing/opening movements by net travel,
holds between a closing and the next opening movement, transition windows around each hold
boundary, and one label per frame.
"""

from __future__ import annotations

import enum
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from tacdata.phases.options import PhaseOptions

__all__ = [
    "PHASES",
    "Movement",
    "MovementKind",
    "Phase",
    "Segmentation",
    "filter_width",
    "find_holds",
    "find_movements",
    "label_phases",
    "segment",
]


class Phase(enum.IntEnum):
    """Phase label of a frame; ``NONE`` marks frames of episodes without a hold."""

    NONE = -1
    APPROACH = 0
    TRANSITION = 1
    SUSTAINED = 2
    POST_CONTACT = 3
    BETWEEN = 4

    @property
    def label(self) -> str:
        """Lower-case name used in files (``post_contact``)."""
        return self.name.lower()


#: The five phases of the protocol, in reporting order.
PHASES: tuple[Phase, ...] = (
    Phase.APPROACH,
    Phase.TRANSITION,
    Phase.SUSTAINED,
    Phase.POST_CONTACT,
    Phase.BETWEEN,
)


class MovementKind(enum.StrEnum):
    """A movement closes, opens, or travels too little to count."""

    CLOSING = "closing"
    OPENING = "opening"
    DISCARDED = "discarded"


@dataclass(frozen=True)
class Movement:
    """A maximal run ``[start, end]`` (inclusive) of movement frames.

    Attributes:
        start: First movement frame ``a``.
        end: Last movement frame ``b``.
        net_mm: Net travel ``wf_b - wf_{a-1}`` in millimetres (negative: closing).
        kind: Closing, opening or discarded.
    """

    start: int
    end: int
    net_mm: float
    kind: MovementKind


@dataclass(frozen=True)
class Segmentation:
    """Everything the phase segmentation found in one width trace.

    Attributes:
        filtered_mm: ``(N,)`` median-filtered width ``wf`` in millimetres.
        speed_mm_s: ``(N,)`` finger speed ``|wf_t - wf_{t-1}| * fps`` in mm/s, ``v_0 = 0``.
        movements: Every movement, kept or discarded, in time order.
        holds: Kept holds as ``(s, e)`` frame ranges, ``e`` exclusive.
        short_holds: Closing-then-opening gaps shorter than the minimum hold (discarded).
        phase: ``(N,)`` int8 :class:`Phase` of each frame.
    """

    filtered_mm: np.ndarray
    speed_mm_s: np.ndarray
    movements: tuple[Movement, ...]
    holds: tuple[tuple[int, int], ...]
    short_holds: tuple[tuple[int, int], ...]
    phase: np.ndarray


def filter_width(width_mm: np.ndarray, window: int) -> np.ndarray:
    """Centred running median over ``window`` frames, edges padded with the first/last value."""
    w = np.asarray(width_mm, dtype=np.float64)
    if window <= 1 or len(w) == 0:
        return w.copy()
    filtered: np.ndarray = median_filter(w, size=window, mode="nearest")
    return filtered


def find_movements(filtered_mm: np.ndarray, *, fps: float, options: PhaseOptions) -> list[Movement]:
    """Maximal runs of frames with speed above the threshold, classified by net travel."""
    wf = filtered_mm
    moving = _speed(wf, fps) > options.speed_mm_s
    edges = np.diff(np.concatenate([[0], moving.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    movements = []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        # v_0 = 0, so a >= 1 and wf_{a-1} exists
        net = float(wf[b] - wf[a - 1])
        if net < -options.travel_mm:
            kind = MovementKind.CLOSING
        elif net > options.travel_mm:
            kind = MovementKind.OPENING
        else:
            kind = MovementKind.DISCARDED
        movements.append(Movement(start=a, end=b, net_mm=net, kind=kind))
    return movements


def find_holds(
    movements: Sequence[Movement], *, options: PhaseOptions
) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Holds ``[b_close + 1, a_open)`` of each closing movement followed by an opening one.

    Returns the kept holds and those shorter than ``min_hold_frames``.
    """
    kept = [m for m in movements if m.kind is not MovementKind.DISCARDED]
    holds: list[tuple[int, int]] = []
    short: list[tuple[int, int]] = []
    for close, open_ in itertools.pairwise(kept):
        if close.kind is MovementKind.CLOSING and open_.kind is MovementKind.OPENING:
            s, e = close.end + 1, open_.start
            (holds if e - s >= options.min_hold_frames else short).append((s, e))
    return holds, short


def label_phases(frames: int, holds: Sequence[tuple[int, int]], *, window: int) -> np.ndarray:
    """One :class:`Phase` per frame, highest priority first: transition, sustained,
    approach, post-contact, between; all ``NONE`` when there is no hold."""
    if not holds:
        return np.full(frames, Phase.NONE, dtype=np.int8)
    phase = np.full(frames, Phase.BETWEEN, dtype=np.int8)
    phase[: holds[0][0]] = Phase.APPROACH
    phase[holds[-1][1] :] = Phase.POST_CONTACT
    for s, e in holds:
        phase[s:e] = Phase.SUSTAINED
    for s, e in holds:
        for b in (s, e):
            phase[max(0, b - window) : min(frames, b + window)] = Phase.TRANSITION
    return phase


def segment(width_mm: np.ndarray, *, fps: float, options: PhaseOptions) -> Segmentation:
    """Run the whole segmentation on a width trace in millimetres sampled at ``fps`` Hz."""
    wf = filter_width(width_mm, options.median_window)
    movements = find_movements(wf, fps=fps, options=options)
    holds, short = find_holds(movements, options=options)
    return Segmentation(
        filtered_mm=wf,
        speed_mm_s=_speed(wf, fps),
        movements=tuple(movements),
        holds=tuple(holds),
        short_holds=tuple(short),
        phase=label_phases(len(wf), holds, window=options.window_frames),
    )


def _speed(wf: np.ndarray, fps: float) -> np.ndarray:
    v = np.zeros(len(wf), dtype=np.float64)
    if len(wf) > 1:
        v[1:] = np.abs(np.diff(wf)) * fps
    return v
