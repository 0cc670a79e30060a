"""How a running task tells its driver how far it got, wherever the task runs.

A task calls :func:`report` with a small picklable event (ingest: frames staged so far); the
executor running it carries the event to the ``on_progress`` callback given to
:meth:`~tacdata.executor.Executor.map`, which it calls in the driver's calling thread. Outside
an executor :func:`report` does nothing.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["Cancelled", "ProgressSink", "call_reporting", "report"]

T = TypeVar("T")
R = TypeVar("R")

#: Where a task's events go: a callback taking one event.
ProgressSink = Callable[[Any], None]

_thread = threading.local()
#: The sink of a pool process (set by the pool's initializer): every task there reports to it.
_process_sink: ProgressSink | None = None


class Cancelled(Exception):  # noqa: N818 (a signal, not a failure: nobody reads its result)
    """Raised by :func:`report` inside a task whose results nobody will read any more."""


def report(event: Any) -> None:
    """Hand ``event`` to whoever runs this task (a no-op outside an executor).

    Raises:
        Cancelled: The run stopped early; the task should give up (its result is discarded).
    """
    sink: ProgressSink | None = getattr(_thread, "sink", None) or _process_sink
    if sink is not None:
        sink(event)


def call_reporting(fn: Callable[[T], R], item: T, sink: ProgressSink) -> R:
    """``fn(item)`` in this thread, its :func:`report` calls going to ``sink``."""
    before = getattr(_thread, "sink", None)
    _thread.sink = sink
    try:
        return fn(item)
    finally:
        _thread.sink = before


def set_process_sink(sink: ProgressSink | None) -> None:
    """Send every :func:`report` of this process (outside :func:`call_reporting`) to ``sink``."""
    global _process_sink
    _process_sink = sink
