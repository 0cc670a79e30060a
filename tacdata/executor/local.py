"""Run per-episode tasks in this process or in a pool of local worker processes."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import TypeVar

from tacdata.executor.base import Executor

__all__ = ["LocalExecutor"]

T = TypeVar("T")
R = TypeVar("R")


class LocalExecutor(Executor):
    """``workers`` processes on this machine (``1``: in-process; ``None``: one per core).

    Args:
        workers: Worker processes; ``1`` runs every task in the calling process.
        preload: Modules each worker imports once at start (forkserver preload).
    """

    name = "local"

    def __init__(self, workers: int | None = None, *, preload: Sequence[str] = ()) -> None:
        self.workers = workers if workers is not None else (os.cpu_count() or 1)
        self.preload = list(preload)

    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[R]:
        """``fn(item)`` per item in input order; at most ``2 * workers`` submitted ahead."""
        if self.workers <= 1 or len(items) <= 1:
            yield from map(fn, items)
            return
        # forkserver: workers fork from a clean server, never from a parent holding decoder or
        # OpenCV thread locks (a plain fork can deadlock there)
        context = multiprocessing.get_context("forkserver")
        if self.preload:
            context.set_forkserver_preload(self.preload)
        with ProcessPoolExecutor(max_workers=min(self.workers, len(items)), mp_context=context) as pool:
            ahead = 2 * self.workers
            futures: dict[Future[R], int] = {}
            done: dict[int, R] = {}
            submitted = yielded = 0
            try:
                while yielded < len(items):
                    while submitted < len(items) and submitted - yielded < ahead:
                        futures[pool.submit(fn, items[submitted])] = submitted
                        submitted += 1
                    finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                    for f in finished:
                        done[futures.pop(f)] = f.result()
                    while yielded in done:
                        yield done.pop(yielded)
                        yielded += 1
            finally:
                for f in futures:
                    f.cancel()
