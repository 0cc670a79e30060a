"""Stage episodes in worker processes (or in-process) and hand outcomes back in source order."""

from __future__ import annotations

import os
import pickle
import shutil
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tacdata import errors as _errors
from tacdata.errors import TacdataError
from tacdata.ingest.episode import StagedEpisode, stage_episode
from tacdata.ingest.options import IngestOptions
from tacdata.schema import RigSchema
from tacdata.sources.base import EpisodeReader

__all__ = ["Job", "ProgressEvent", "run_jobs"]


@dataclass(frozen=True)
class ProgressEvent:
    """What a progress callback hears: ``planned``, ``frames`` or ``episode`` (done/skipped/failed)."""

    kind: str
    episodes: int = 0
    frames: int = 0
    source_id: str | None = None
    status: str | None = None


@dataclass(frozen=True)
class Job:
    order: int
    reader: EpisodeReader
    source_hash: str
    files: list[dict[str, Any]]
    folder: Path


_QUEUE: Any = None


def _init_worker(q: Any) -> None:
    global _QUEUE
    _QUEUE = q


def _stage_job(
    job: Job, schema: RigSchema, opts: IngestOptions, on_frames: Callable[[int], None] | None = None
) -> StagedEpisode | dict[str, Any]:
    """Stage one job; errors come back as dicts (exceptions with context do not pickle well)."""
    cached = StagedEpisode.load(job.folder)
    if cached is not None and cached.source_hash == job.source_hash:
        return cached
    if job.folder.exists():
        shutil.rmtree(job.folder)

    def report(k: int) -> None:
        if on_frames is not None:
            on_frames(k)
        elif _QUEUE is not None:
            _QUEUE.put(k)

    try:
        return stage_episode(
            job.reader,
            schema,
            opts,
            job.folder,
            source_hash=job.source_hash,
            files=job.files,
            on_frames=report,
        )
    except TacdataError as exc:
        shutil.rmtree(job.folder, ignore_errors=True)
        return exc.context()
    except Exception as exc:
        shutil.rmtree(job.folder, ignore_errors=True)
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return {
            "error": "InternalError",
            "message": f"unexpected error while staging ({tb}); please report it",
            "episode": job.reader.episode_id,
            "file": None,
            "stream": None,
            "time_s": None,
        }


def _as_error(ctx: dict[str, Any]) -> TacdataError:
    cls = getattr(_errors, str(ctx.get("error")), TacdataError)
    if not (isinstance(cls, type) and issubclass(cls, TacdataError)):
        cls = TacdataError
    return cls(
        ctx["message"],
        episode=ctx.get("episode"),
        file=ctx.get("file"),
        stream=ctx.get("stream"),
        time_s=ctx.get("time_s"),
    )


def run_jobs(
    jobs: list[Job], schema: RigSchema, opts: IngestOptions, emit: Callable[[ProgressEvent], None]
) -> Iterator[tuple[Job, StagedEpisode | TacdataError]]:
    """Stage jobs (in parallel when asked) and yield outcomes in source order."""
    workers = opts.workers if opts.workers is not None else (os.cpu_count() or 1)
    if workers <= 1 or len(jobs) <= 1 or not _picklable(jobs):
        yield from _staged_in_thread(jobs, schema, opts, emit)
        return
    from tacdata.executor.local import worker_context

    ctx = worker_context()
    q = ctx.Queue()
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)), mp_context=ctx, initializer=_init_worker, initargs=(q,)
    )
    futures: dict[Future[Any], int] = {
        pool.submit(_stage_job, j, schema, opts): k for k, j in enumerate(jobs)
    }
    done: dict[int, StagedEpisode | TacdataError] = {}
    nxt = 0
    try:
        pending = set(futures)
        while nxt < len(jobs):
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(q, emit)
            for f in finished:
                got = f.result()
                done[futures[f]] = got if isinstance(got, StagedEpisode) else _as_error(got)
            while nxt in done:
                yield jobs[nxt], done.pop(nxt)
                nxt += 1
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        _drain(q, emit)
        q.close()


class _CancelledError(Exception):
    """Raised inside a staging thread whose outcomes nobody will read any more."""


def _staged_in_thread(
    jobs: list[Job], schema: RigSchema, opts: IngestOptions, emit: Callable[[ProgressEvent], None]
) -> Iterator[tuple[Job, StagedEpisode | TacdataError]]:
    """Stage episodes in a background thread, in order, while the caller appends them.

    Appending an episode to the dataset (LeRobot's writer: Python, holding the GIL) then
    overlaps staging the next one (decoding and encoding: native threads, outside the GIL).
    Progress reaches ``emit`` from the calling thread. When the caller stops early (an error
    without ``--keep-going``), the episode being staged is abandoned within 30 frames.
    """
    import queue
    import threading

    events: queue.Queue[tuple[str, Any]] = queue.Queue()
    cancel = threading.Event()

    def frames(k: int) -> None:
        if cancel.is_set():
            raise _CancelledError
        events.put(("frames", k))

    def stage_all() -> None:
        try:
            for job in jobs:
                if cancel.is_set():
                    return
                events.put(("staged", _stage_job(job, schema, opts, frames)))
        finally:
            events.put(("end", None))

    thread = threading.Thread(target=stage_all, name="tacdata-stage", daemon=True)
    thread.start()
    try:
        for job in jobs:
            while True:
                kind, value = events.get()
                if kind == "frames":
                    emit(ProgressEvent("frames", frames=int(value)))
                    continue
                if kind == "end":
                    raise TacdataError("the staging thread stopped before every episode was staged")
                yield job, value if isinstance(value, StagedEpisode) else _as_error(value)
                break
    finally:
        cancel.set()
        thread.join()


def _drain(q: Any, emit: Callable[[ProgressEvent], None]) -> None:
    import queue as _queue

    while True:
        try:
            k = q.get_nowait()
        except (_queue.Empty, OSError, ValueError):
            return
        emit(ProgressEvent("frames", frames=int(k)))


def _picklable(jobs: list[Job]) -> bool:
    try:
        pickle.dumps(jobs[0])
    except Exception:
        return False
    return True
