"""Run per-episode tasks in this process, a background thread, or a pool of local processes."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import queue
import threading
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from typing import Any, TypeVar

from tacdata import interrupt
from tacdata.executor import progress
from tacdata.executor.base import Executor
from tacdata.executor.progress import ProgressSink

__all__ = ["WORKER_PRELOAD", "LocalExecutor", "worker_context"]

T = TypeVar("T")
R = TypeVar("R")

#: What tacdata's worker processes import before they fork: both per-episode stacks (a process
#: has one forkserver, whichever command starts it first). Names only: the executor imports
#: neither.
WORKER_PRELOAD = ("tacdata.ingest.episode", "tacdata.phases.run")
#: Imported after every other preload: freezes what they imported (:mod:`tacdata.preload`).
_FREEZE = "tacdata.preload"
#: Name of the thread that runs tasks ahead of the caller (``run_ahead`` with one worker).
RUN_AHEAD_THREAD = "tacdata-run-ahead"
#: Name of the thread that keeps the pool busy.
FEEDER_THREAD = "tacdata-feeder"
#: How often the pool's feeder passes workers' progress events on, at the latest (seconds).
_PROGRESS_POLL_S = 0.1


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
    """``workers`` on this machine (``None``: one per core).

    Two ways to share the work with the caller, chosen by what the caller does with results:

    * ``run_ahead=False`` (phases): the calling process is one of the workers. It runs tasks
      itself beside ``workers - 1`` pool processes, so the pool's start-up (each process
      imports the analysis stack, about half a second) overlaps work instead of delaying all
      of it; ``workers=1`` runs every task in the calling thread.
    * ``run_ahead=True`` (ingest): the caller is busy with each result (appending an episode
      to the dataset), so tasks run ahead of it: in ``workers`` pool processes, or with
      ``workers=1`` in one background thread of this process (native decode and encode
      threads overlap the caller's Python work). When the caller stops early, a task still
      running in that thread is abandoned at its next :func:`~tacdata.executor.progress.report`.

    Tasks or items that do not pickle run in this process (as with ``workers=1``).

    Args:
        workers: Workers, this process included when ``run_ahead`` is off.
        preload: Further modules each worker imports once at start (forkserver preload).
        run_ahead: Run tasks ahead of the caller instead of in it (see above).
    """

    name = "local"

    def __init__(
        self, workers: int | None = None, *, preload: Sequence[str] = (), run_ahead: bool = False
    ) -> None:
        self.workers = workers if workers is not None else (os.cpu_count() or 1)
        self.preload = list(preload)
        self.run_ahead = run_ahead

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_progress: ProgressSink | None = None
    ) -> Generator[R, None, None]:
        """``fn(item)`` per item, yielded in input order; progress events to ``on_progress``."""
        sink = on_progress or _ignore
        processes = self._processes(fn, items)
        if processes == 0 and not self.run_ahead:
            for item in items:
                yield progress.call_reporting(fn, item, sink)
            return
        run = _Run(len(items))
        first = None if self.run_ahead else run.claim()  # this process starts at once
        events: Any = None
        pool: ProcessPoolExecutor | None = None
        if processes:
            context = worker_context(self.preload)
            events = context.Queue()
            pool = ProcessPoolExecutor(
                max_workers=processes,
                mp_context=context,
                initializer=progress.set_process_sink,
                initargs=(events.put,),
            )
            helper = threading.Thread(
                target=_feed, args=(pool, processes, fn, items, run, events), name=FEEDER_THREAD, daemon=True
            )
        else:
            helper = threading.Thread(
                target=_work_ahead, args=(fn, items, run), name=RUN_AHEAD_THREAD, daemon=True
            )
        helper.start()
        try:
            if first is not None:
                run.put(first, progress.call_reporting(fn, items[first], sink))
            for k in range(len(items)):
                while True:
                    for event in run.take_events():
                        sink(event)
                    if run.has(k):
                        break
                    index = None if self.run_ahead else run.claim()
                    if index is None:
                        run.wait_for(k)
                    else:
                        run.put(index, progress.call_reporting(fn, items[index], sink))
                yield run.pop(k)
        finally:
            run.stop()
            if pool is not None:
                if interrupt.received() is not None:
                    _end_workers(pool)  # SIGINT/SIGTERM: no waiting for episodes nobody will read
                pool.shutdown(wait=True, cancel_futures=True)
            helper.join()
            if events is not None:
                _drain(events, run)
                events.close()
            for event in run.take_events():
                sink(event)

    def _processes(self, fn: Callable[[T], R], items: Sequence[T]) -> int:
        """Pool processes for this map: none when one worker does or a task does not pickle."""
        workers = min(self.workers, len(items))
        processes = workers if self.run_ahead else workers - 1
        if processes <= 0 or (self.run_ahead and workers <= 1) or not _picklable(fn, items[0]):
            return 0
        return processes


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's worker processes (what they staged is redone by the next run)."""
    # The standard library has no public way before Python 3.14 (terminate_workers).
    processes: dict[int, Any] = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        process.kill()


def _ignore(event: Any) -> None:
    """The progress sink of a map nobody listens to."""


def _picklable(fn: Callable[[Any], Any], item: Any) -> bool:
    try:
        pickle.dumps((fn, item))
    except Exception:
        return False
    return True


class _Run:
    """Which items are claimed, results and progress events not yet handed to the caller.

    Shared by the caller and one helper thread (the pool's feeder or the run-ahead worker).
    """

    def __init__(self, n: int) -> None:
        self._n = n
        self._next = 0
        self._stopped = False
        self._results: dict[int, object] = {}
        self._events: list[Any] = []
        self._error: BaseException | None = None
        self._changed = threading.Condition()

    @property
    def stopped(self) -> bool:
        with self._changed:
            return self._stopped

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

    def event(self, event: Any) -> None:
        """A task's progress event, passed on to the caller's sink from the calling thread."""
        with self._changed:
            self._events.append(event)
            self._changed.notify_all()

    def take_events(self) -> list[Any]:
        with self._changed:
            events, self._events = self._events, []
            return events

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
        """Until result ``index`` or an event arrives; raises a task's error."""
        with self._changed:
            while index not in self._results and not self._events and self._error is None:
                self._changed.wait()
            self._raise()

    def pop(self, index: int) -> Any:
        with self._changed:
            return self._results.pop(index)

    def stop(self) -> None:
        with self._changed:
            self._stopped = True
            self._changed.notify_all()

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error


def _work_ahead(fn: Callable[[T], R], items: Sequence[T], run: _Run) -> None:
    """The run-ahead thread: items in order, until none is left or the caller stopped."""

    def sink(event: Any) -> None:
        if run.stopped:
            raise progress.Cancelled
        run.event(event)

    try:
        while (index := run.claim()) is not None:
            result = progress.call_reporting(fn, items[index], sink)
            if run.stopped:
                return
            run.put(index, result)
    except progress.Cancelled:
        return
    except BaseException as exc:  # handed to the caller, which re-raises it
        run.fail(exc)


def _feed(
    pool: ProcessPoolExecutor,
    processes: int,
    fn: Callable[[T], R],
    items: Sequence[T],
    run: _Run,
    events: Any,
) -> None:
    """Keep every pool process busy (the next item goes out the moment one finishes) and pass
    the workers' progress events on."""
    running: dict[Future[R], int] = {}
    try:
        while True:
            while len(running) < processes and (index := run.claim()) is not None:
                running[pool.submit(fn, items[index])] = index
            _drain(events, run)
            if not running or run.stopped:
                # stopped: nobody reads the running tasks' results, and a task the pool's
                # shutdown cancelled after queueing it would never finish
                return
            finished, _ = wait(running, timeout=_PROGRESS_POLL_S, return_when=FIRST_COMPLETED)
            _drain(events, run)
            for future in finished:
                run.put(running.pop(future), future.result())
    except BaseException as exc:  # handed to the caller, which re-raises it
        run.fail(exc)


def _drain(events: Any, run: _Run) -> None:
    """Move the progress events pool workers queued so far to ``run``."""
    while True:
        try:
            event = events.get_nowait()
        except (queue.Empty, OSError, ValueError):
            return
        run.event(event)
