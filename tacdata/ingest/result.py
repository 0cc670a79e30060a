"""What an ingest run returns: the episodes written, skipped and failed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tacdata.errors import TacdataError

__all__ = ["IngestResult", "WrittenEpisode"]


@dataclass(frozen=True)
class WrittenEpisode:
    """One episode appended to the dataset.

    Attributes:
        episode_index: Its ``episode_index`` in the dataset.
        source_id: Its episode identifier in the sources.
        frames: Control ticks (dataset frames) written.
        timings: Seconds spent per staging step (decode, tile, encode, remux ...).
    """

    episode_index: int
    source_id: str
    frames: int
    timings: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class IngestResult:
    """Outcome of a run: what was written, skipped and failed.

    Attributes:
        out: The dataset folder.
        written: Episodes appended by this run, in dataset order.
        skipped: Source ids already in the dataset.
        failed: Why each bad episode was left out (its error, with episode, file and stream).
        warnings: Notes on episodes that were written (copy mode not possible, ...).
        frames: Frames written.
        seconds: Wall time of the run.
        error_report: The JSON error report, when an episode failed.
    """

    out: Path
    written: list[WrittenEpisode] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[TacdataError] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    frames: int = 0
    seconds: float = 0.0
    error_report: Path | None = None

    @property
    def ok(self) -> bool:
        """No episode failed."""
        return not self.failed

    @property
    def frames_per_s(self) -> float:
        """Frames written per second of wall time."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0
