"""Injected tactile faults, so the audit is tested on known answers: a delayed view, a frozen
view (the same frame repeated) and a dead view (one constant image).

Each fault wraps a view's renderer (``frame index -> image``); the recorder writes whatever
the wrapped renderer returns, and the ground truth records what was injected.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tacdata.errors import TacdataError

__all__ = ["FaultKind", "TactileFault", "dead", "delayed", "frozen", "parse_fault"]

Renderer = Callable[[int], np.ndarray]


class FaultKind(enum.StrEnum):
    """What is wrong with the view."""

    FROZEN = "frozen"  # the frame at ``start_s`` repeats for ``duration_s``
    DEAD = "dead"  # one constant image all episode


@dataclass(frozen=True)
class TactileFault:
    """A broken tactile view in one episode.

    Attributes:
        kind: Frozen or dead.
        view: Tactile camera name (``left_wrist_left_tactile``).
        episode: Recording index of the episode (0 for the first recorded).
        start_s: Frozen: when the view freezes (seconds from the episode start).
        duration_s: Frozen: for how long the frame repeats.
    """

    kind: FaultKind
    view: str
    episode: int
    start_s: float = 0.0
    duration_s: float = 2.0


def parse_fault(text: str) -> TactileFault:
    """``KIND:VIEW:EPISODE[:START_S[:DURATION_S]]``, e.g. ``frozen:left_wrist_left_tactile:1:0:2``.

    Raises:
        TacdataError: The text does not have that form.
    """
    parts = text.split(":")
    try:
        kind = FaultKind(parts[0])
        view, episode = parts[1], int(parts[2])
        times = [float(p) for p in parts[3:5]]
    except (ValueError, IndexError):
        raise TacdataError(
            f"bad fault {text!r}: expected KIND:VIEW:EPISODE[:START_S[:DURATION_S]] with KIND frozen "
            "or dead, e.g. frozen:left_wrist_left_tactile:1:0:2"
        ) from None
    return TactileFault(kind, view, episode, *times)


def delayed(render: Renderer, frames: int) -> Renderer:
    """The view shows what happened ``frames`` earlier (the first frame until then)."""
    if frames <= 0:
        return render
    return lambda i: render(max(0, i - frames))


def frozen(render: Renderer, first: int, count: int) -> Renderer:
    """Frames ``[first, first + count)`` repeat frame ``first`` exactly."""
    held: list[np.ndarray] = []

    def out(i: int) -> np.ndarray:
        if first <= i < first + count:
            if not held:
                held.append(render(i))
            return held[0]
        return render(i)

    return out


def dead(render: Renderer) -> Renderer:
    """One constant image (the view's first frame) for the whole episode."""
    held: list[np.ndarray] = []

    def out(i: int) -> np.ndarray:
        if not held:
            held.append(render(0))
        return held[0]

    return out
