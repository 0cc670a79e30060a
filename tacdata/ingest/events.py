"""What an ingest run tells its ``progress`` callback as it goes."""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["EpisodeStatus", "ProgressEvent", "ProgressKind"]


class ProgressKind(enum.StrEnum):
    """What a :class:`ProgressEvent` reports."""

    PLANNED = "planned"  # ``episodes``: how many episodes the run handles (written, skipped, failed)
    FRAMES = "frames"  # ``frames``: control ticks staged since the episode's previous event
    EPISODE = "episode"  # one episode is finished: ``source_id``, ``status`` (``frames`` when written)


class EpisodeStatus(enum.StrEnum):
    """How an episode ended in the run."""

    DONE = "done"  # appended to the dataset
    SKIPPED = "skipped"  # already in the dataset (same source hash)
    FAILED = "failed"  # see the run's error report


@dataclass(frozen=True)
class ProgressEvent:
    """One step of an ingest run; which fields are set depends on ``kind``."""

    kind: ProgressKind
    episodes: int = 0
    frames: int = 0
    source_id: str | None = None
    status: EpisodeStatus | None = None

    @classmethod
    def planned(cls, episodes: int) -> ProgressEvent:
        """The run handles ``episodes`` episodes."""
        return cls(ProgressKind.PLANNED, episodes=episodes)

    @classmethod
    def staged_frames(cls, frames: int) -> ProgressEvent:
        """``frames`` more control ticks are staged."""
        return cls(ProgressKind.FRAMES, frames=frames)

    @classmethod
    def episode(cls, source_id: str, status: EpisodeStatus, frames: int = 0) -> ProgressEvent:
        """Episode ``source_id`` finished with ``status``."""
        return cls(ProgressKind.EPISODE, frames=frames, source_id=source_id, status=status)
