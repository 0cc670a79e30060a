"""One exception tree for the whole library.

Every error raised on bad input is a :class:`TacdataError` that carries where it happened
(:class:`ErrorContext`: episode, file, stream, time), so a run over a thousand episodes can
report precisely what went wrong where and carry on with the rest.

An error pickles whole (type, message, context, anything a subclass adds), so it crosses
process and Ray task boundaries as it is. Code that knows more context than the raiser adds it with
:meth:`TacdataError.with_context`, the one way to do so::

    except TacdataError as exc:
        raise exc.with_context(episode=episode_id) from exc.__cause__
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Self

__all__ = [
    "AlignmentError",
    "DatasetError",
    "DecodeError",
    "ErrorContext",
    "ExecutorError",
    "SchemaError",
    "SourceError",
    "StorageFullError",
    "TacdataError",
]


@dataclass(frozen=True)
class ErrorContext:
    """Where an error happened; every field is optional.

    Attributes:
        episode: Episode identifier (usually its path relative to the source root).
        file: The file that caused the error.
        stream: The stream (camera folder, CSV, topic) that caused the error.
        time_s: Time in seconds within the episode, when the error is tied to one.
    """

    episode: str | None = None
    file: str | None = None
    stream: str | None = None
    time_s: float | None = None

    def filled(self, other: ErrorContext) -> ErrorContext:
        """This context with the fields it lacks taken from ``other`` (this one's win)."""
        return replace(
            self, **{f.name: getattr(other, f.name) for f in fields(self) if getattr(self, f.name) is None}
        )

    def describe(self) -> str:
        """``episode E, stream S, file F, t=T s``: the prefix of an error's one-line message."""
        where = []
        if self.episode is not None:
            where.append(f"episode {self.episode}")
        if self.stream is not None:
            where.append(f"stream {self.stream}")
        if self.file is not None:
            where.append(f"file {self.file}")
        if self.time_s is not None:
            where.append(f"t={self.time_s:.3f}s")
        return ", ".join(where)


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
        super().__init__(message)
        self.message = message
        self.where = ErrorContext(
            episode=episode, file=str(file) if file is not None else None, stream=stream, time_s=time_s
        )

    @property
    def episode(self) -> str | None:
        """Episode identifier, if known."""
        return self.where.episode

    @property
    def file(self) -> str | None:
        """The file that caused the error, if known."""
        return self.where.file

    @property
    def stream(self) -> str | None:
        """The stream that caused the error, if known."""
        return self.where.stream

    @property
    def time_s(self) -> float | None:
        """Time in seconds within the episode, if the error is tied to one."""
        return self.where.time_s

    def with_context(
        self,
        *,
        episode: str | None = None,
        file: str | Path | None = None,
        stream: str | None = None,
        time_s: float | None = None,
    ) -> Self:
        """A copy of this error with the context it lacks filled in (what it has wins).

        The copy keeps the type, message, traceback and cause; the original is left as it is.
        """
        more = ErrorContext(
            episode=episode, file=str(file) if file is not None else None, stream=stream, time_s=time_s
        )
        copy: Self = _rebuild(type(self), self.args, {**self.__dict__, "where": self.where.filled(more)})
        copy.__cause__, copy.__context__ = self.__cause__, self.__context__
        copy.__suppress_context__ = self.__suppress_context__
        return copy.with_traceback(self.__traceback__)

    def as_dict(self) -> dict[str, str | float | None]:
        """The error as a JSON-ready dict (error reports): type, message and context."""
        return {
            "error": type(self).__name__,
            "message": self.message,
            "episode": self.episode,
            "file": self.file,
            "stream": self.stream,
            "time_s": self.time_s,
        }

    def __str__(self) -> str:
        prefix = self.where.describe()
        return f"{prefix}: {self.message}" if prefix else self.message

    def __reduce__(self) -> tuple[Any, ...]:
        # Rebuilt without calling __init__: subclasses may take other arguments, and the
        # state (message, context, anything a subclass adds) is restored as it was.
        return (_rebuild, (type(self), self.args, self.__dict__))


def _rebuild(cls: type[TacdataError], args: tuple[Any, ...], state: dict[str, Any]) -> Any:
    error = cls.__new__(cls, *args)
    error.args = args
    error.__dict__.update(state)
    return error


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


class StorageFullError(DatasetError):
    """The disk filled up, or a quota or file size limit was reached, while writing (stops a run)."""


class ExecutorError(TacdataError):
    """Per-episode work could not be scheduled or kept running (cluster unreachable, task lost)."""
