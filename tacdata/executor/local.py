"""Run per-episode tasks in this process or in a pool of local worker processes."""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from typing import TypeVar

from tacdata.executor.base import Executor

__all__ = ["WORKER_PRELOAD", "LocalExecutor", "worker_context"]

T = TypeVar("T")
R = TypeVar("R")

#: What tacdata's worker processes import before they fork: both per-episode stacks (a process
#: has one forkserver, whichever command starts it first), then :mod:`tacdata.preload`.
WORKER_PRELOAD = ("tacdata.ingest.episode", "tacdata.phases.run", "tacdata.preload")


def worker_context(extra: Sequence[str] = ()) -> BaseContext:
    """The multiprocessing context of tacdata's local pools: forkserver, imports preloaded.

    forkserver, because workers then fork from a clean server and never from a parent that
    holds decoder or OpenCV thread locks (a plain fork can deadlock there). The preload takes
    effect when the process starts its forkserver, on its first pool.
    """
    context = multiprocessing.get_context("forkserver")
    modules = [*WORKER_PRELOAD[:-1], *(m for m in extra if m not in WORKER_PRELOAD), WORKER_PRELOAD[-1]]
    context.set_forkserver_preload(modules)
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
        processes = workers - 1
        pool = ProcessPoolExecutor(max_workers=processes, mp_context=worker_context(self.preload))
        # Starting a process blocks until the forkserver has imported its preload, so the pool
        # is started from a thread while this process runs the first task.
        starting = threading.Thread(target=_start, args=(pool, processes), daemon=True)
        starting.start()
        in_flight: dict[Future[R], int] = {}
        done: dict[int, R] = {0: fn(items[0])}
        assigned, yielded = 1, 0
        starting.join()
        try:
            while yielded < len(items):
                # keep the pool busy, but never queue more than it runs: the rest stays free
                # for this process to take
                while assigned < len(items) and len(in_flight) < processes:
                    in_flight[pool.submit(fn, items[assigned])] = assigned
                    assigned += 1
                for future in [f for f in in_flight if f.done()]:
                    done[in_flight.pop(future)] = future.result()
                if yielded in done:
                    yield done.pop(yielded)
                    yielded += 1
                elif assigned < len(items):
                    done[assigned] = fn(items[assigned])
                    assigned += 1
                else:
                    wait(in_flight, return_when=FIRST_COMPLETED)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _start(pool: ProcessPoolExecutor, processes: int) -> None:
    """Make ``pool`` start its processes (it starts one per task submitted while none is idle)."""
    for future in [pool.submit(os.getpid) for _ in range(processes)]:
        future.result()
