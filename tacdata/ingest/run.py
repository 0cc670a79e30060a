"""``ingest()``: raw episodes in, one LeRobot v3.0 dataset out, resumable and crash-safe.

Episodes are staged in parallel (:func:`tacdata.ingest.episode.stage_episode`, one process
per worker) and appended by a single writer in source order, inside a transaction that is
swapped into place atomically (:mod:`tacdata.ingest.txn`). Re-running over the same sources
skips episodes already in the dataset (by source hash) and reuses episodes already staged.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tacdata import errors as _errors
from tacdata.errors import DatasetError, SourceError, TacdataError
from tacdata.ingest.episode import StagedEpisode, plan_video_features, stage_episode
from tacdata.ingest.options import IngestOptions, VideoFeature
from tacdata.ingest.provenance import source_provenance
from tacdata.ingest.txn import Transaction, output_lock, sidecar
from tacdata.ingest.writer import DatasetWriter, read_tacdata_meta
from tacdata.schema import AlignmentSpec, RigSchema
from tacdata.sources.base import EpisodeReader
from tacdata.sources.registry import open_episodes

__all__ = ["IngestResult", "ProgressEvent", "ingest"]


@dataclass(frozen=True)
class ProgressEvent:
    """What a progress callback hears: ``planned``, ``frames`` or ``episode`` (done/skipped/failed)."""

    kind: str
    episodes: int = 0
    frames: int = 0
    source_id: str | None = None
    status: str | None = None


@dataclass(frozen=True)
class IngestResult:
    """Outcome of a run: what was written, skipped and failed."""

    out: Path
    written: list[dict[str, Any]] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    frames: int = 0
    seconds: float = 0.0
    error_report: Path | None = None

    @property
    def ok(self) -> bool:
        """No episode failed."""
        return not self.failed

    @property
    def frames_per_s(self) -> float:
        """Frames written per second of wall time."""
        return self.frames / self.seconds if self.seconds > 0 else 0.0


@dataclass(frozen=True)
class _Job:
    order: int
    reader: EpisodeReader
    source_hash: str
    files: list[dict[str, Any]]
    folder: Path


def ingest(
    sources: Sequence[Path],
    *,
    schema: RigSchema,
    out: Path,
    options: IngestOptions | None = None,
    progress: Callable[[ProgressEvent], None] | None = None,
    error_report: Path | None = None,
    **overrides: Any,
) -> IngestResult:
    """Ingest every episode under ``sources`` into the LeRobot v3.0 dataset ``out``.

    Args:
        sources: Raw source roots, episode folders or files (any registered reader).
        schema: The rig schema.
        out: Dataset folder; appended to when it is a tacdata dataset.
        options: Run options; keyword ``overrides`` replace single fields
            (e.g. ``view_features=True, workers=1``).
        progress: Called with :class:`ProgressEvent` as work advances.
        error_report: Where to write the JSON error report (default ``<out>.errors.json``).

    Raises:
        TacdataError: Bad sources or output, or (without ``keep_going``) the first bad
            episode; episodes appended before it stay in the dataset.
    """
    opts = replace(options or IngestOptions(), **overrides)
    schema = _effective_schema(schema, opts)
    out = Path(out)
    started = time.monotonic()
    readers = _discover(sources, schema)
    videos = plan_video_features(schema, opts)
    report_path = Path(error_report) if error_report else out.with_name(out.name + ".errors.json")
    emit = progress or (lambda e: None)
    with output_lock(out):
        Transaction.recover(out)
        fresh = _check_output(out, opts)
        if not fresh:
            _check_features(out, schema, videos)
        known = set() if fresh else _known_hashes(out)
        staging = sidecar(out, "staging")
        fingerprint = _fingerprint(schema, videos)
        jobs, skipped, failed = _plan(readers, known, staging, fingerprint)
        emit(ProgressEvent("planned", episodes=len(jobs) + len(skipped) + len(failed)))
        for sid in skipped:
            emit(ProgressEvent("episode", source_id=sid, status="skipped"))
        session = _Session(out, schema, videos, opts, fresh=fresh)
        first_error: TacdataError | None = None
        written: list[dict[str, Any]] = []
        warnings = _changed_sources(out, jobs) if not fresh else []
        try:
            for job, outcome in _run(jobs, schema, opts, emit):
                if isinstance(outcome, StagedEpisode):
                    index = session.append(outcome)
                    written.append(
                        {
                            "episode_index": index,
                            "source_id": job.reader.episode_id,
                            "frames": outcome.length,
                            "timings": outcome.timings,
                        }
                    )
                    warnings += [f"{job.reader.episode_id}: {w}" for w in outcome.warnings]
                    emit(
                        ProgressEvent(
                            "episode", frames=outcome.length, source_id=job.reader.episode_id, status="done"
                        )
                    )
                    continue
                failed.append(outcome.context())
                emit(ProgressEvent("episode", source_id=job.reader.episode_id, status="failed"))
                if not opts.keep_going:
                    first_error = outcome
                    break
            session.commit()
        except BaseException:
            session.abort()
            raise
        shutil.rmtree(staging, ignore_errors=True)  # committed or useless now; kept only on a crash
    report = None
    if failed:
        report = _write_report(report_path, out, written, skipped, failed)
    if first_error is not None:
        raise first_error
    return IngestResult(
        out=out,
        written=written,
        skipped=skipped,
        failed=failed,
        warnings=warnings,
        frames=sum(w["frames"] for w in written),
        seconds=time.monotonic() - started,
        error_report=report,
    )


class _Session:
    """The open transaction and writer; commits every ``commit_every_s`` and at the end."""

    def __init__(
        self, out: Path, schema: RigSchema, videos: list[VideoFeature], opts: IngestOptions, *, fresh: bool
    ) -> None:
        self.out, self.schema, self.videos, self.opts = out, schema, videos, opts
        self.fresh = fresh
        self.txn: Transaction | None = None
        self.writer: DatasetWriter | None = None
        self.since = 0.0

    def append(self, staged: StagedEpisode) -> int:
        if self.writer is None:
            self.txn = Transaction(self.out, fresh=self.fresh)
            work = self.txn.begin()
            self.writer = DatasetWriter(
                work, schema=self.schema, videos=self.videos, repo_id=self.opts.repo_id
            )
            self.since = time.monotonic()
        index = self.writer.append(staged)
        if time.monotonic() - self.since >= self.opts.commit_every_s:
            self.commit()
        return index

    def commit(self) -> None:
        if self.writer is None or self.txn is None:
            return
        self.writer.finalize()
        self.txn.commit()
        self.fresh = False
        self.writer = None
        self.txn = None

    def abort(self) -> None:
        if self.txn is not None:
            self.txn.abort()
        self.writer = None
        self.txn = None


def _effective_schema(schema: RigSchema, opts: IngestOptions) -> RigSchema:
    if opts.tolerance_s is None and opts.max_hold is None:
        return schema
    a = schema.alignment
    alignment = AlignmentSpec(
        tolerance_s=opts.tolerance_s if opts.tolerance_s is not None else a.tolerance_s,
        max_hold=opts.max_hold if opts.max_hold is not None else a.max_hold,
        index_fallback=a.index_fallback,
    )
    doc = dict(schema.document)
    doc["alignment"] = {
        **doc.get("alignment", {}),
        "tolerance_s": alignment.tolerance_s,
        "max_hold": alignment.max_hold,
    }
    return replace(schema, alignment=alignment, document=doc)


def _discover(sources: Sequence[Path], schema: RigSchema) -> list[EpisodeReader]:
    if isinstance(sources, str | Path):
        sources = [Path(sources)]
    if not sources:
        raise SourceError("no sources given; pass one or more raw session folders or files")
    options = None
    if schema.source.layout.value != "folder":
        from tacdata.sources.messages.options import schema_source_options

        options = schema_source_options(schema)
    readers: list[EpisodeReader] = []
    for src in sources:
        found = list(open_episodes(Path(src), options))
        if not found:
            raise SourceError(f"no episodes found under {src}", file=src)
        readers += found
    return readers


def _check_output(out: Path, opts: IngestOptions) -> bool:
    """Whether the run starts a fresh dataset; raises when ``out`` must not be touched."""
    if not out.exists():
        return True
    if not out.is_dir():
        raise DatasetError(f"output {out} exists and is not a folder; choose another --out", file=out)
    if not any(out.iterdir()):
        return True
    is_lerobot = (out / "meta" / "info.json").is_file()
    if opts.overwrite:
        if not is_lerobot:
            raise DatasetError(
                f"refusing to overwrite {out}: it is not a LeRobot dataset (no meta/info.json)", file=out
            )
        return True
    if read_tacdata_meta(out) is None:
        what = "a LeRobot dataset not written by tacdata" if is_lerobot else "not a dataset"
        raise DatasetError(
            f"output {out} exists and is {what}; pass --overwrite to replace it or choose another --out",
            file=out,
        )
    return False


def _check_features(out: Path, schema: RigSchema, videos: list[VideoFeature]) -> None:
    """Refuse to append when the run would write other features than the dataset has."""
    info = json.loads((out / "meta" / "info.json").read_text())
    have = set(info.get("features", {})) - {
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    }
    want = set(schema.features) | {v.key for v in videos}
    if have != want:
        missing, extra = sorted(want - have), sorted(have - want)
        raise DatasetError(
            f"cannot append to {out}: it was written with other features (this run adds "
            f"{', '.join(missing) or 'none'} and lacks {', '.join(extra) or 'none'}); use the same schema "
            "and options, --overwrite, or another --out",
            file=out,
        )


def _known_hashes(out: Path) -> set[str]:
    meta = read_tacdata_meta(out) or {}
    return {e.get("source_hash", "") for e in meta.get("episodes", [])}


def _changed_sources(out: Path, jobs: list[_Job]) -> list[str]:
    """Warnings for episodes whose id is in the dataset already but whose files changed."""
    meta = read_tacdata_meta(out) or {}
    before = {e.get("source_id"): e.get("episode_index") for e in meta.get("episodes", [])}
    return [
        f"{j.reader.episode_id}: already in the dataset as episode {before[j.reader.episode_id]} but its "
        "files changed since; it is appended again as a new episode"
        for j in jobs
        if j.reader.episode_id in before
    ]


def _fingerprint(schema: RigSchema, videos: list[VideoFeature]) -> str:
    doc = {"schema": schema.to_dict(), "videos": [v.describe() for v in videos], "v": 1}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:12]


def _plan(
    readers: list[EpisodeReader], known: set[str], staging: Path, fingerprint: str
) -> tuple[list[_Job], list[str], list[dict[str, Any]]]:
    jobs: list[_Job] = []
    skipped: list[str] = []
    failed: list[dict[str, Any]] = []
    seen = set(known)
    for i, reader in enumerate(readers):
        try:
            digest, files = source_provenance(reader)
        except TacdataError as exc:
            failed.append(exc.context())
            continue
        if digest in seen:
            skipped.append(reader.episode_id)
            continue
        seen.add(digest)
        jobs.append(_Job(i, reader, digest, files, staging / f"{digest[:24]}-{fingerprint}"))
    return jobs, skipped, failed


_QUEUE: Any = None


def _init_worker(q: Any) -> None:
    global _QUEUE
    _QUEUE = q


def _stage_job(
    job: _Job, schema: RigSchema, opts: IngestOptions, on_frames: Callable[[int], None] | None = None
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


def _run(
    jobs: list[_Job], schema: RigSchema, opts: IngestOptions, emit: Callable[[ProgressEvent], None]
) -> Iterator[tuple[_Job, StagedEpisode | TacdataError]]:
    """Stage jobs (in parallel when asked) and yield outcomes in source order."""
    workers = opts.workers if opts.workers is not None else (os.cpu_count() or 1)
    if workers <= 1 or len(jobs) <= 1 or not _picklable(jobs):
        for job in jobs:
            got = _stage_job(job, schema, opts, lambda k: emit(ProgressEvent("frames", frames=k)))
            yield job, got if isinstance(got, StagedEpisode) else _as_error(got)
        return
    import multiprocessing as mp

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["tacdata.ingest.episode"])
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


def _drain(q: Any, emit: Callable[[ProgressEvent], None]) -> None:
    import queue as _queue

    while True:
        try:
            k = q.get_nowait()
        except (_queue.Empty, OSError, ValueError):
            return
        emit(ProgressEvent("frames", frames=int(k)))


def _picklable(jobs: list[_Job]) -> bool:
    try:
        pickle.dumps(jobs[0])
    except Exception:
        return False
    return True


def _write_report(
    path: Path, out: Path, written: list[dict[str, Any]], skipped: list[str], failed: list[dict[str, Any]]
) -> Path:
    data = {"dataset": str(out), "written": len(written), "skipped": len(skipped), "failed": failed}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)
    return path
