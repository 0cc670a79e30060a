"""Teleoperated gripper-width profiles with their ground-truth holds.

A profile is built from piecewise-linear segments on the control clock. Every closing or
opening move is fast (well above the 10 mm/s movement threshold of the Q2 protocol) and moves
at least 4 mm, so the ground truth written here is what an exact implementation of the
protocol must recover: a hold starts the frame after the last closing move ends and ends at
the first frame of the opening move.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tacdata.synth.tasks import TaskPreset

__all__ = ["GripperProfile", "make_profile"]

_OPEN_MM = (82.0, 95.0)
_SPEED_MM_S = (45.0, 140.0)
_NOISE_MM = 0.03


@dataclass
class GripperProfile:
    """A width trace and what happened in it.

    Attributes:
        width_mm: ``(N,)`` measured width in millimetres (with sensor noise).
        command_mm: ``(N,)`` commanded width in millimetres (noise-free, one step ahead).
        holds: Ground-truth holds as ``(s, e)`` frame ranges, ``e`` exclusive.
        contact: ``(N,)`` float gel indentation in 0..1 (0: no contact).
        contact_onsets: Frame where each object first touches the gel.
        releases: Frame where each object leaves the gel.
        staircase_pauses: ``(start, end)`` of pauses inside staircase closures.
        partial_reopens: ``(start, end)`` of partial reopenings between objects.
        twitches: Frames of small (< 3 mm) grip adjustments inside holds.
        object_width_mm: Width of each grasped object.
    """

    width_mm: np.ndarray
    command_mm: np.ndarray
    holds: list[tuple[int, int]]
    contact: np.ndarray
    contact_onsets: list[int] = field(default_factory=list)
    releases: list[int] = field(default_factory=list)
    staircase_pauses: list[tuple[int, int]] = field(default_factory=list)
    partial_reopens: list[tuple[int, int]] = field(default_factory=list)
    twitches: list[int] = field(default_factory=list)
    object_width_mm: list[float] = field(default_factory=list)


class _Builder:
    """Appends flat and ramp segments to a width trace, one frame per control tick."""

    def __init__(self, start_mm: float, fps: int, rng: np.random.Generator) -> None:
        self.values: list[float] = [start_mm]
        self.fps = fps
        self.rng = rng

    @property
    def now(self) -> int:
        return len(self.values) - 1

    @property
    def width(self) -> float:
        return self.values[-1]

    def flat(self, seconds: float, *, min_frames: int = 1) -> None:
        n = max(min_frames, round(seconds * self.fps))
        self.values.extend([self.width] * n)

    def ramp(self, target_mm: float) -> tuple[int, int]:
        """Move to ``target_mm`` at a teleop speed; returns the movement frames ``[a, b]``."""
        speed = self.rng.uniform(*_SPEED_MM_S)
        distance = abs(target_mm - self.width)
        n = max(1, int(np.ceil(distance / speed * self.fps)))
        start = self.width
        a = self.now + 1
        self.values.extend(start + (target_mm - start) * (np.arange(1, n + 1) / n))
        return a, self.now


def make_profile(preset: TaskPreset, *, fps: int, rng: np.random.Generator) -> GripperProfile:
    """Sample one episode's gripper profile for a task preset."""
    open_mm = rng.uniform(*_OPEN_MM)
    b = _Builder(open_mm, fps, rng)
    holds: list[tuple[int, int]] = []
    onsets: list[int] = []
    releases: list[int] = []
    pauses: list[tuple[int, int]] = []
    reopens: list[tuple[int, int]] = []
    twitches: list[int] = []
    objects: list[float] = []
    # (frame, width at which the gel is touched) for each object, to derive contact later.
    touch: list[tuple[float, int, int]] = []

    b.flat(rng.uniform(*preset.approach_s), min_frames=20)
    for obj in range(preset.objects):
        obj_mm = rng.uniform(*preset.object_width_mm)
        # After a partial reopening the next object may be drawn wider than the fingers are
        # open; keep its closure a real (>= 4 mm) closing move, as the docstring promises.
        obj_mm = min(obj_mm, b.width - 4.0)
        objects.append(obj_mm)
        squeeze = rng.uniform(1.5, 3.0)
        # Staircase closure: 1-3 steps, pauses of up to a second between them. Every step but
        # the last stops short of the object; the last one touches and squeezes the gel.
        steps = int(rng.integers(1, 4))
        gap = b.width - obj_mm
        cuts: list[float] = []
        if steps > 1:
            cuts = np.sort(rng.uniform(0.25, 0.85, size=steps - 1))[::-1].tolist()
        for cut in cuts:
            target = obj_mm + squeeze + 4.0 + (gap - squeeze - 8.0) * cut
            if b.width - target < 4.0:
                continue
            b.ramp(target)
            p0 = b.now + 1
            b.flat(rng.uniform(0.2, 1.0), min_frames=6)
            pauses.append((p0, b.now + 1))
        a, close_end = b.ramp(obj_mm)
        touch_frame = _first_crossing(b.values, a, obj_mm + squeeze, falling=True)
        onsets.append(touch_frame)
        hold_start = close_end + 1
        hold_frames = round(rng.uniform(*preset.hold_s) * fps)
        if hold_frames > 45 and rng.random() < 0.5:
            # A small regrasp (1-2 mm) inside the hold: a movement the protocol discards.
            b.flat(rng.uniform(0.3, 0.45) * hold_frames / fps)
            b.values.append(b.width - rng.uniform(1.0, 2.0))
            twitches.append(b.now)
            b.flat((hold_frames - (b.now - hold_start + 1)) / fps, min_frames=10)
        else:
            b.flat(hold_frames / fps, min_frames=20)
        last = obj == preset.objects - 1
        target = open_mm if last else b.width + rng.uniform(*preset.reopen_mm)
        a_open, open_end = b.ramp(target)
        holds.append((hold_start, a_open))
        release = _first_crossing(b.values, a_open, obj_mm + squeeze, falling=False)
        releases.append(release)
        touch.append((obj_mm + squeeze, touch_frame, release))
        if not last:
            reopens.append((a_open, open_end + 1))
            b.flat(rng.uniform(*preset.between_s), min_frames=20)
    b.flat(rng.uniform(*preset.post_s), min_frames=20)

    command = np.asarray(b.values, dtype=np.float64)
    n = len(command)
    width = command + rng.normal(0.0, _NOISE_MM, size=n)
    contact = np.zeros(n, dtype=np.float64)
    for touch_mm, on, off in touch:
        span = np.arange(on, off)
        depth = np.clip((touch_mm - command[span]) / max(touch_mm - min(command[span]), 1e-6), 0, 1)
        contact[span] = np.maximum(contact[span], 0.25 + 0.75 * depth)
    return GripperProfile(
        width_mm=width,
        command_mm=command,
        holds=holds,
        contact=contact,
        contact_onsets=onsets,
        releases=releases,
        staircase_pauses=pauses,
        partial_reopens=reopens,
        twitches=twitches,
        object_width_mm=objects,
    )


def _first_crossing(values: list[float], start: int, level: float, *, falling: bool) -> int:
    """First frame at or after ``start`` where the trace is past ``level``."""
    for i in range(start, len(values)):
        if (values[i] <= level) if falling else (values[i] > level):
            return i
    return len(values) - 1
