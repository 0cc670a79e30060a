"""One exception tree for the whole library.

Every error raised on bad input is a :class:`TacdataError` that carries its context
(episode, file, stream, time) as attributes, so a run over a thousand episodes can report
precisely what went wrong where and carry on with the rest.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "AlignmentError",
    "DatasetError",
    "DecodeError",
    "ExecutorError",
    "SchemaError",
    "SourceError",
    "TacdataError",
]


class TacdataError(Exception):
    """Base class of every error tacdata raises on purpose.

    Args:
        message: What went wrong and, where possible, how to fix it.
        episode: Episode identifier (usually its path relative to the source root).
        file: The file that caused the error.
        stream: The stream (camera folder, CSV, topic) that caused the error.
        time_s: Time in seconds within the episode, when the error is tied to one.
    """

    def __init__(
        self,
        message: str,
        *,
        episode: str | None = None,
        file: str | Path | None = None,
        stream: str | None = None,
        time_s: float | None = None,
    ) -> None:
        self.message = message
        self.episode = episode
        self.file = str(file) if file is not None else None
        self.stream = stream
        self.time_s = time_s
        super().__init__(self.__str__())

    def context(self) -> dict[str, str | float | None]:
        """The error as a JSON-ready dict (for error reports)."""
        return {
            "error": type(self).__name__,
            "message": self.message,
            "episode": self.episode,
            "file": self.file,
            "stream": self.stream,
            "time_s": self.time_s,
        }

    def __str__(self) -> str:
        where = []
        if self.episode is not None:
            where.append(f"episode {self.episode}")
        if self.stream is not None:
            where.append(f"stream {self.stream}")
        if self.file is not None:
            where.append(f"file {self.file}")
        if self.time_s is not None:
            where.append(f"t={self.time_s:.3f}s")
        prefix = ", ".join(where)
        return f"{prefix}: {self.message}" if prefix else self.message


class SourceError(TacdataError):
    """A raw recording is missing, unreadable or inconsistent."""


class DecodeError(SourceError):
    """A video or message could not be decoded (corrupt, truncated, unsupported)."""


class AlignmentError(TacdataError):
    """Streams cannot be aligned onto the control clock within tolerance."""


class SchemaError(TacdataError):
    """A rig or canvas schema is invalid."""


class DatasetError(TacdataError):
    """A LeRobot dataset is missing, malformed or inconsistent."""


class ExecutorError(TacdataError):
    """Per-episode work could not be scheduled or kept running (cluster unreachable, task lost)."""
