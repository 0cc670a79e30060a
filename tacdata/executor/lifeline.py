"""Worker processes die with the process that started them, never outliving its lock.

tacdata's pools fork their workers from one forkserver (:func:`tacdata.executor.local.
worker_context`). When the command is killed, the forkserver is meant to exit as its *alive*
pipe closes, but its interpreter shutdown can hang on what the preloaded libraries started,
and a worker in the middle of an episode would go on decoding and writing into the staging
folder after the run's output lock is gone. So the forkserver watches its parent and leaves
with ``os._exit`` the moment it is gone, and every process it forks asks the kernel for
``SIGKILL`` when the forkserver ends (``prctl(PR_SET_PDEATHSIG)``, Linux; elsewhere the same
watchdog thread).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["bind_forkserver", "die_with_parent"]

_PR_SET_PDEATHSIG = 1
_POLL_S = 0.2


def die_with_parent(parent: int) -> None:
    """Kill this process as soon as ``parent`` (its parent's pid) is no longer its parent."""
    if not _set_parent_death_signal():
        threading.Thread(target=_watch, args=(parent,), name="tacdata-lifeline", daemon=True).start()
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)


def bind_forkserver() -> None:
    """In the forkserver: end with the command that started it, and take every child along."""
    me = os.getpid()
    threading.Thread(target=_watch, args=(os.getppid(),), name="tacdata-lifeline", daemon=True).start()
    os.register_at_fork(after_in_child=lambda: die_with_parent(me))


def _set_parent_death_signal() -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_POLL_S)
    os._exit(1)
