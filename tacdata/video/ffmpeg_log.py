"""FFmpeg's logging without PyAV's Python log callback, which deadlocks threaded decoders.

PyAV can route FFmpeg's log lines to Python's ``logging`` through a C callback that takes the
GIL. Any ``av.logging.set_level(...)`` installs it; importing ``torchvision.io`` does (LeRobot
imports it), so most processes that use LeRobot have it. A decoder's frame threads log from
inside FFmpeg; freeing a threaded decoder (a generator closed mid-stream, a file closed
after a seek) waits for those threads while holding the GIL, and a thread blocked in the
callback waiting for the GIL never finishes: the process hangs in ``avcodec_free_context``
(PyAV-Org/PyAV#751, #909). :func:`no_python_log_callback` puts FFmpeg's own C callback
(stderr) back; every place that turns frame threads on calls it first.

FFmpeg's own lines (``moov atom not found``) would print beside tacdata's one-line errors,
which already carry FFmpeg's reason; :func:`ffmpeg_quiet` keeps only fatal ones, unless
``TACDATA_FFMPEG_LOGLEVEL`` (``error``, ``warning``, ``info``, ...) asks for more.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

__all__ = ["LOGLEVEL_VARIABLE", "ffmpeg_quiet", "no_python_log_callback"]

#: The environment variable that sets FFmpeg's log level in tacdata's processes.
LOGLEVEL_VARIABLE = "TACDATA_FFMPEG_LOGLEVEL"
#: FFmpeg's log levels by name (libavutil/log.h).
_LEVELS = {
    "quiet": -8,
    "panic": 0,
    "fatal": 8,
    "error": 16,
    "warning": 24,
    "info": 32,
    "verbose": 40,
    "debug": 48,
}
_DONE = False


def no_python_log_callback() -> None:
    """Route FFmpeg's logs to its C default callback (stderr), never through Python.

    Cheap; call it right before starting frame threads, since a later import (LeRobot's
    ``torchvision``) can install PyAV's Python callback again.
    """
    import av.logging

    av.logging.restore_default_callback()


def ffmpeg_quiet() -> None:
    """Route FFmpeg logs to its C default callback and show only fatal ones (or the level
    ``TACDATA_FFMPEG_LOGLEVEL`` names; an unknown name counts as ``error``)."""
    global _DONE
    import av

    no_python_log_callback()
    if _DONE:
        return
    _DONE = True
    name = os.environ.get(LOGLEVEL_VARIABLE, "fatal").strip().lower()
    level = _LEVELS.get(name, _LEVELS["error"])
    libs = sorted((Path(av.__file__).parent.parent / "av.libs").glob("libavutil*.so*"))
    for lib in libs or [Path("libavutil.so")]:
        try:
            ctypes.CDLL(str(lib)).av_log_set_level(level)
        except (OSError, AttributeError):
            continue
