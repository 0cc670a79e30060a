"""The two timelines every logged sample sits on: ``frame_index`` and ``timestamp``.

``frame_index`` is the control step (a sequence); ``timestamp`` is the time since the
episode's first control step (a duration). Video frames carry their own capture times and the
control step nearest to them, so a dropped camera frame leaves a gap instead of shifting
every later frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

__all__ = ["FRAME_INDEX", "TIMESTAMP", "SampleTimes", "nearest_ticks"]

FRAME_INDEX = "frame_index"
TIMESTAMP = "timestamp"


@dataclass(frozen=True)
class SampleTimes:
    """Where each logged sample sits: control step and nanoseconds since the episode start.

    Attributes:
        frame_index: ``(N,)`` int64 control step of each sample.
        time_ns: ``(N,)`` int64 time of each sample since the episode start, in ns.
    """

    frame_index: np.ndarray
    time_ns: np.ndarray

    @classmethod
    def regular(cls, n: int, fps: float, *, start: int = 0) -> SampleTimes:
        """``n`` samples at ``fps`` Hz from control step ``start`` (``i / fps`` seconds)."""
        index = np.arange(start, start + n, dtype=np.int64)
        return cls(index, np.round(index * (1e9 / fps)).astype(np.int64))

    def __len__(self) -> int:
        return len(self.frame_index)

    def head(self, n: int) -> SampleTimes:
        """The first ``n`` samples."""
        return SampleTimes(self.frame_index[:n], self.time_ns[:n])

    def columns(self, start: int = 0, stop: int | None = None) -> list[rr.TimeColumn]:
        """Index columns for ``rr.send_columns`` over samples ``[start, stop)``."""
        sl = slice(start, stop)
        return [
            rr.TimeColumn(FRAME_INDEX, sequence=self.frame_index[sl]),
            rr.TimeColumn(TIMESTAMP, duration=self.time_ns[sl].astype("timedelta64[ns]")),
        ]


def nearest_ticks(control_ns: np.ndarray, sample_ns: np.ndarray) -> np.ndarray:
    """Index of the control step nearest each sample time, made strictly increasing.

    Two camera frames that jitter onto one control step keep distinct steps (the later moves
    one on), so no video sample hides another on the ``frame_index`` timeline.
    """
    control_ns = np.asarray(control_ns, dtype=np.int64)
    sample_ns = np.asarray(sample_ns, dtype=np.int64)
    right = np.clip(np.searchsorted(control_ns, sample_ns), 1, max(1, len(control_ns) - 1))
    left = right - 1
    if len(control_ns) < 2:
        return np.arange(len(sample_ns), dtype=np.int64)
    pick_left = np.abs(sample_ns - control_ns[left]) <= np.abs(control_ns[right] - sample_ns)
    ticks = np.where(pick_left, left, right).astype(np.int64)
    # strictly increasing: ticks[i] >= ticks[i-1] + 1  <=>  ticks[i] - i is non-decreasing
    offset = np.arange(len(ticks), dtype=np.int64)
    return np.maximum.accumulate(ticks - offset) + offset
