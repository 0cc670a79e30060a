"""The one translation of PyAV/FFmpeg failures into :class:`~tacdata.errors.DecodeError`.

PyAV raises ``av.error.FFmpegError`` subclasses for bad bitstreams, ``OSError`` for missing or
unreadable files and ``IndexError`` when a container has no video stream; every decoder catches
:data:`FFMPEG_ERRORS` and raises :func:`decode_error`, so a broken video reads the same from
ingest, phases, view, train and check.
"""

from __future__ import annotations

from pathlib import Path

import av

from tacdata.errors import DecodeError

__all__ = ["FFMPEG_ERRORS", "decode_error"]

#: What PyAV raises on a missing, truncated, corrupt or video-less file.
FFMPEG_ERRORS: tuple[type[BaseException], ...] = (av.error.FFmpegError, IndexError, OSError)


def decode_error(
    exc: BaseException,
    what: str,
    *,
    file: str | Path | None = None,
    episode: str | None = None,
    stream: str | None = None,
    time_s: float | None = None,
    hint: str = "the file is missing, corrupt or truncated",
) -> DecodeError:
    """``DecodeError("<what> (<FFmpeg's message>); <hint>")`` with its context (raise it ``from exc``).

    ``hint`` says what the failure means for the user (and the fix, where there is one).
    """
    why = str(exc).strip() or type(exc).__name__
    return DecodeError(f"{what} ({why}); {hint}", episode=episode, stream=stream, file=file, time_s=time_s)
