"""Run per-episode tasks in this process or in a pool of local worker processes."""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from typing import Any, TypeVar

from tacdata.executor.base import Executor

__all__ = ["WORKER_PRELOAD", "LocalExecutor", "worker_context"]

T = TypeVar("T")
R = TypeVar("R")

#: What tacdata's worker processes import before they fork: both per-episode stacks (a process
#: has one forkserver, whichever command starts it first).
WORKER_PRELOAD = ("tacdata.ingest.episode", "tacdata.phases.run")
#: Imported after every other preload: freezes what they imported (:mod:`tacdata.preload`).
_FREEZE = "tacdata.preload"


def worker_context(extra: Sequence[str] = ()) -> BaseContext:
    """The multiprocessing context of tacdata's local pools: forkserver, imports preloaded.

    forkserver, because workers then fork from a clean server and never from a parent that
    holds decoder or OpenCV thread locks (a plain fork can deadlock there). The preload takes
    effect when the process starts its forkserver, on its first pool.
    """
    context = multiprocessing.get_context("forkserver")
    modules = [*WORKER_PRELOAD, *(m for m in extra if m not in WORKER_PRELOAD)]
    context.set_forkserver_preload([*modules, _FREEZE])
    return context


class LocalExecutor(Executor):
    """``workers`` on this machine (``1``: in-process; ``None``: one per core).

    With ``workers > 1`` the calling process is one of the workers: it runs tasks itself beside
    ``workers - 1`` pool processes, so the pool's start-up (each process imports the analysis
    stack, about half a second) overlaps work instead of delaying all of it.

    Args:
        workers: Workers, this process included; ``1`` runs every task in the calling process.
        preload: Further modules each worker imports once at start (forkserver preload).
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, preload: Sequence[str] = ()) -> None:
        self.workers = workers if workers is not None else (os.cpu_count() or 1)
        self.preload = list(preload)

    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[R]:
        """``fn(item)`` per item, yielded in input order."""
        workers = min(self.workers, len(items))
        if workers <= 1:
            yield from map(fn, items)
            return
        pool = ProcessPoolExecutor(max_workers=workers - 1, mp_context=worker_context(self.preload))
        tasks = _Tasks(len(items))
        first = tasks.claim()  # this process starts at once; the pool needs half a second
        feeder = threading.Thread(target=_feed, args=(pool, workers - 1, fn, items, tasks), daemon=True)
        feeder.start()
        try:
            if first is not None:
                tasks.put(first, fn(items[first]))
            for k in range(len(items)):
                while not tasks.has(k):
                    index = tasks.claim()
                    if index is None:
                        tasks.wait_for(k)
                    else:
                        tasks.put(index, fn(items[index]))
                yield tasks.pop(k)
        finally:
            tasks.stop()
            pool.shutdown(wait=True, cancel_futures=True)
            feeder.join()


class _Tasks:
    """Which items are claimed, and the results not yet yielded; shared by caller and feeder."""

    def __init__(self, n: int) -> None:
        self._n = n
        self._next = 0
        self._stopped = False
        self._results: dict[int, object] = {}
        self._error: BaseException | None = None
        self._changed = threading.Condition()

    def claim(self) -> int | None:
        """The next unclaimed item, or ``None`` when none is left (or the run stopped)."""
        with self._changed:
            if self._stopped or self._next >= self._n:
                return None
            self._next += 1
            return self._next - 1

    def put(self, index: int, result: object) -> None:
        with self._changed:
            self._results[index] = result
            self._changed.notify_all()

    def fail(self, error: BaseException) -> None:
        with self._changed:
            self._error = self._error or error
            self._stopped = True
            self._changed.notify_all()

    def has(self, index: int) -> bool:
        with self._changed:
            self._raise()
            return index in self._results

    def wait_for(self, index: int) -> None:
        with self._changed:
            while index not in self._results and self._error is None:
                self._changed.wait()
            self._raise()

    def pop(self, index: int) -> Any:
        with self._changed:
            return self._results.pop(index)

    def stop(self) -> None:
        with self._changed:
            self._stopped = True

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error


def _feed(
    pool: ProcessPoolExecutor, processes: int, fn: Callable[[T], R], items: Sequence[T], tasks: _Tasks
) -> None:
    """Keep every pool process busy: the next item goes out the moment one finishes."""
    running: dict[Future[R], int] = {}
    try:
        while True:
            while len(running) < processes and (index := tasks.claim()) is not None:
                running[pool.submit(fn, items[index])] = index
            if not running:
                return
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                tasks.put(running.pop(future), future.result())
    except BaseException as exc:  # handed to the caller, which re-raises it
        tasks.fail(exc)
