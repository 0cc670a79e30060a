"""SIGINT and SIGTERM stop a command cleanly, and its exit code says which signal it was.

Python turns SIGINT (Ctrl-C) into ``KeyboardInterrupt``, but SIGTERM (``kill``, a job
scheduler, ``docker stop``) ends the process on the spot: no transaction aborted, no worker
stopped. :func:`install` makes both unwind the command the same way (``KeyboardInterrupt`` in
the main thread), so the open transaction is aborted (committed episodes stay), the output
lock is released and the pool's workers are ended (:class:`tacdata.executor.LocalExecutor`).
The CLI then exits with ``128 + signal``: 130 for SIGINT, 143 for SIGTERM. A second signal
while the command unwinds ends the process at once, as a crash does; the next run recovers.
A block that must not stop halfway (a transaction's swap) runs under :func:`deferred`: a
signal arriving there takes effect when it ends.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from types import FrameType

__all__ = ["SIGNALS", "deferred", "install", "received"]

#: The signals a command stops cleanly on.
SIGNALS = (signal.SIGINT, signal.SIGTERM)

_received: int | None = None
_deferring = 0  # nesting depth of deferred() blocks
_pending = False  # a signal arrived inside one


def install() -> None:
    """Stop on SIGINT and SIGTERM by unwinding the main thread (no-op outside it)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in SIGNALS:
        signal.signal(sig, _on_signal)


def received() -> int | None:
    """The signal that stopped this process's command, if one did."""
    return _received


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Run the block to its end: SIGINT/SIGTERM arriving inside it stop the command after it."""
    global _deferring, _pending
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _pending:
            _pending = False
            raise KeyboardInterrupt


def _on_signal(signum: int, frame: FrameType | None) -> None:
    global _received, _pending
    if _received is not None and not _pending:
        os._exit(128 + signum)  # asked twice: no more waiting for the cleanup
    _received = signum
    if _deferring:
        _pending = True
        return
    raise KeyboardInterrupt
