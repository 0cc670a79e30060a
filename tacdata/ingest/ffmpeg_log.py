"""FFmpeg's log level without PyAV's Python log callback (which can deadlock threaded decoders)."""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["ffmpeg_quiet"]

_AV_LOG_ERROR = 16
_DONE = False


def ffmpeg_quiet(level: int = _AV_LOG_ERROR) -> None:
    """Route FFmpeg logs to its C default callback and show only ``level`` and worse."""
    global _DONE
    import av
    import av.logging

    av.logging.restore_default_callback()
    if _DONE:
        return
    _DONE = True
    libs = sorted((Path(av.__file__).parent.parent / "av.libs").glob("libavutil*.so*"))
    for lib in libs or [Path("libavutil.so")]:
        try:
            ctypes.CDLL(str(lib)).av_log_set_level(level)
        except (OSError, AttributeError):
            continue
