"""The deployment write-back delay ``d``, to replay offline what the robot does online.

A correction conditioned at chunk offset ``m`` is written back from ``m + d``, where ``d`` is
the largest correction latency (in control steps) over the last ``window`` corrections,
starting at ``initial`` before any has been measured (docs/design.md, "Training samples").
"""

from __future__ import annotations

from collections import deque

from tacdata.errors import TacdataError

__all__ = ["WriteBackDelay"]


class WriteBackDelay:
    """Running ``d``: the maximum of the last ``window`` latencies, ``initial`` until one arrives."""

    def __init__(self, *, window: int = 10, initial: int = 2) -> None:
        if window < 1 or initial < 0:
            raise TacdataError(f"window={window} must be >= 1 and initial={initial} >= 0")
        self.initial = initial
        self._recent: deque[int] = deque(maxlen=window)

    @property
    def d(self) -> int:
        """Control steps between the conditioning offset and the first step written back."""
        return max(self._recent) if self._recent else self.initial

    def record(self, latency_steps: int) -> int:
        """Record one correction's latency (control steps, rounded up by the caller); return ``d``."""
        if latency_steps < 0:
            raise TacdataError(f"latency {latency_steps} steps must be >= 0")
        self._recent.append(int(latency_steps))
        return self.d

    def replay(self, latencies: list[int]) -> list[int]:
        """``d`` in force at each correction of a recorded latency series (before recording it)."""
        out = []
        for lat in latencies:
            out.append(self.d)
            self.record(lat)
        return out
