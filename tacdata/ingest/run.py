"""``ingest()``: raw episodes in, one LeRobot v3.0 dataset out, resumable and crash-safe.

Episodes are staged in parallel (:func:`tacdata.ingest.episode.stage_episode`, one process
per worker) and appended by a single writer in source order, inside a transaction that is
swapped into place atomically (:mod:`tacdata.ingest.txn`). Re-running over the same sources
skips episodes already in the dataset (by source hash) and reuses episodes already staged.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Callable, Sequence
from contextlib import closing
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

from tacdata.dataset.format import is_dataset
from tacdata.dataset.reader import TacdataDataset
from tacdata.diskfull import is_storage_full, storage_full_error
from tacdata.errors import DatasetError, SourceError, StorageFullError, TacdataError
from tacdata.executor import Executor, LocalExecutor
from tacdata.faults import fault_point
from tacdata.ingest.appendable import check_appendable
from tacdata.ingest.episode import STAGED_FILE, StagedEpisode, plan_video_features
from tacdata.ingest.events import EpisodeStatus, ProgressEvent
from tacdata.ingest.options import IngestOptions, VideoFeature
from tacdata.ingest.provenance import source_provenance
from tacdata.ingest.result import IngestResult, WrittenEpisode
from tacdata.ingest.stage import StageJob, stage_job
from tacdata.ingest.txn import Transaction, sidecar
from tacdata.ingest.writer import DatasetWriter
from tacdata.lock import dataset_lock
from tacdata.outpath import output_file, resolve_output
from tacdata.schema import AlignmentSpec, RigSchema
from tacdata.sources.base import EpisodeReader
from tacdata.sources.discovery import discover, no_episodes_error

__all__ = ["IngestResult", "ProgressEvent", "ingest"]


def ingest(
    sources: Sequence[Path],
    *,
    schema: RigSchema,
    out: Path,
    options: IngestOptions | None = None,
    progress: Callable[[ProgressEvent], None] | None = None,
    error_report: Path | None = None,
    executor: Executor | None = None,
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
        executor: Where episodes are staged (:mod:`tacdata.executor`, e.g. a Ray cluster);
            ``None``: ``workers`` local processes, or with one worker a background thread,
            staging ahead while this process appends (``LocalExecutor(run_ahead=True)``).

    Raises:
        TacdataError: Bad sources or output, or (without ``keep_going``) the first bad
            episode; episodes appended before it stay in the dataset.
    """
    opts = replace(options or IngestOptions(), **overrides)
    schema = _effective_schema(schema, opts)
    out = resolve_output(Path(out))
    started = time.monotonic()
    readers, discovery_notes, unreadable = _discover(sources, schema, opts)
    videos = plan_video_features(schema, opts)
    report_path = _report_path(error_report, out)
    emit = progress or (lambda e: None)
    with dataset_lock(out):
        fault_point("ingest.locked")
        Transaction.recover(out)
        fresh = _check_output(out, opts)
        if not fresh:
            check_appendable(out, schema, videos)
        known = set() if fresh else _known_hashes(out)
        staging = sidecar(out, "staging")
        fingerprint = _fingerprint(schema, videos)
        jobs, skipped, failed = _plan(readers, known, staging, fingerprint)
        failed = [*unreadable, *failed]
        emit(ProgressEvent.planned(len(jobs) + len(skipped) + len(failed)))
        for sid in skipped:
            emit(ProgressEvent.episode(sid, EpisodeStatus.SKIPPED))
        session = _Session(out, schema, videos, opts, fresh=fresh)
        first_error: TacdataError | None = None
        written: list[WrittenEpisode] = []
        warnings = [*discovery_notes, *(_changed_sources(out, jobs) if not fresh else [])]
        runner = executor or LocalExecutor(opts.workers, run_ahead=True)
        task = partial(stage_job, schema=schema, options=opts)
        try:
            with closing(runner.map(task, jobs, on_progress=emit)) as outcomes:
                for job, got in zip(jobs, outcomes, strict=True):
                    outcome = _on_shared_filesystem(got, job)
                    source_id = job.reader.episode_id
                    if isinstance(outcome, StagedEpisode):
                        fault_point("ingest.staged")
                        index = session.append(outcome)
                        fault_point("ingest.appended")
                        written.append(WrittenEpisode(index, source_id, outcome.length, outcome.timings))
                        warnings += [f"{source_id}: {w}" for w in outcome.warnings]
                        emit(ProgressEvent.episode(source_id, EpisodeStatus.DONE, frames=outcome.length))
                        continue
                    if isinstance(outcome, StorageFullError):
                        raise outcome  # the next episodes could not be written either
                    failed.append(outcome)
                    emit(ProgressEvent.episode(source_id, EpisodeStatus.FAILED))
                    if not opts.keep_going:
                        first_error = outcome
                        break
            session.commit()
        except OSError as exc:
            session.abort()
            if is_storage_full(exc):
                raise storage_full_error(exc, out=out) from exc
            raise DatasetError(
                f"cannot write {out} ({exc.strerror or exc}); nothing of this run was committed since its "
                "last commit, and a rerun resumes",
                file=exc.filename or out,
            ) from exc
        except BaseException:
            session.abort()
            raise
        fault_point("ingest.committed")
        shutil.rmtree(staging, ignore_errors=True)  # committed or useless now; kept only on a crash
        report = _update_report(report_path, out, written, skipped, failed)
    if first_error is not None:
        raise first_error
    return IngestResult(
        out=out,
        written=written,
        skipped=skipped,
        failed=failed,
        warnings=warnings,
        frames=sum(w.frames for w in written),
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
        self.staged: list[Path] = []  # staging folders of the episodes appended since the last commit

    def append(self, staged: StagedEpisode) -> int:
        if self.writer is None:
            self.txn = Transaction(self.out, fresh=self.fresh)
            work = self.txn.begin()
            self.writer = DatasetWriter(
                work, schema=self.schema, videos=self.videos, repo_id=self.opts.repo_id
            )
            self.since = time.monotonic()
        index = self.writer.append(staged)
        self.staged.append(staged.folder)
        if time.monotonic() - self.since >= self.opts.commit_every_s:
            self.commit()
        return index

    def commit(self) -> None:
        if self.writer is None or self.txn is None:
            return
        self.writer.finalize()
        fault_point("ingest.commit")
        self.txn.commit()
        self.fresh = False
        self.writer = None
        self.txn = None
        for folder in self.staged:  # in the dataset now: a rerun skips them, so free their room
            shutil.rmtree(folder, ignore_errors=True)
        self.staged = []

    def abort(self) -> None:
        if self.txn is not None:
            self.txn.abort()
        self.writer = None
        self.txn = None
        self.staged = []  # kept: a rerun appends them again without staging them again


def _on_shared_filesystem(got: StagedEpisode | TacdataError, job: StageJob) -> StagedEpisode | TacdataError:
    """The task's outcome, or an error when its staged episode is not where this process looks."""
    if isinstance(got, TacdataError) or (got.folder / STAGED_FILE).is_file():
        return got
    return DatasetError(
        f"staged episode missing from {got.folder} after its task finished; the staging folder "
        "must be on a filesystem every node shares (put --out there)",
        episode=job.reader.episode_id,
        file=got.folder,
    )


def _effective_schema(schema: RigSchema, opts: IngestOptions) -> RigSchema:
    if opts.tolerance_s is None and opts.max_hold is None:
        return schema
    a = schema.alignment
    alignment = AlignmentSpec(
        tolerance_s=opts.tolerance_s if opts.tolerance_s is not None else a.tolerance_s,
        max_hold=opts.max_hold if opts.max_hold is not None else a.max_hold,
        index_fallback=a.index_fallback,
        tables=a.tables,
    )
    doc = dict(schema.document)
    doc["alignment"] = {
        **doc.get("alignment", {}),
        "tolerance_s": alignment.tolerance_s,
        "max_hold": alignment.max_hold,
    }
    return replace(schema, alignment=alignment, document=doc)


def _discover(
    sources: Sequence[Path], schema: RigSchema, opts: IngestOptions
) -> tuple[list[EpisodeReader], list[str], list[TacdataError]]:
    """Readers of every episode, what was skipped (warnings) and recordings that failed to open.

    Without ``keep_going`` a recording that fails to open stops the run here.
    """
    if isinstance(sources, str | Path):
        sources = [Path(sources)]
    if not sources:
        raise SourceError("no sources given; pass one or more raw session folders or files")
    readers: list[EpisodeReader] = []
    skipped: list[str] = []
    failed: list[TacdataError] = []
    for src in sources:
        found = discover(Path(src), schema)
        if found.failed and not opts.keep_going:
            raise found.failed[0]
        if not found.readers and not found.failed:
            raise no_episodes_error(Path(src), found, schema)
        readers += found.readers
        skipped += [f"skipped {item}" for item in found.skipped]
        failed += found.failed
    return readers, skipped, failed


def _check_output(out: Path, opts: IngestOptions) -> bool:
    """Whether the run starts a fresh dataset; raises when ``out`` must not be touched."""
    if not out.exists():
        return True
    if not out.is_dir():
        raise DatasetError(f"output {out} exists and is not a folder; choose another --out", file=out)
    if not any(out.iterdir()):
        return True
    is_lerobot = is_dataset(out)
    if opts.overwrite:
        if not is_lerobot:
            raise DatasetError(
                f"refusing to overwrite {out}: it is not a LeRobot dataset (no meta/info.json)", file=out
            )
        return True
    if not is_lerobot:
        raise DatasetError(
            f"output {out} exists and is not a dataset; pass --overwrite to replace it or choose another "
            "--out",
            file=out,
        )
    dataset = TacdataDataset.open(out)
    if not dataset.is_tacdata:
        raise DatasetError(
            f"output {out} exists and is a LeRobot dataset not written by tacdata; pass --overwrite to "
            "replace it or choose another --out",
            file=out,
        )
    return False


def _known_hashes(out: Path) -> set[str]:
    return TacdataDataset.open(out).source_hashes()


def _changed_sources(out: Path, jobs: list[StageJob]) -> list[str]:
    """Warnings for episodes whose id is in the dataset already but whose files changed."""
    dataset = TacdataDataset.open(out)
    before: dict[str, int] = {}
    for ep in dataset.episodes:
        prov = dataset.provenance(ep)
        if prov is not None:
            before[prov.source_id] = ep.index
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
) -> tuple[list[StageJob], list[str], list[TacdataError]]:
    jobs: list[StageJob] = []
    skipped: list[str] = []
    failed: list[TacdataError] = []
    seen = set(known)
    for i, reader in enumerate(readers):
        try:
            digest, files = source_provenance(reader)
        except TacdataError as exc:
            failed.append(exc)
            continue
        if digest in seen:
            skipped.append(reader.episode_id)
            continue
        seen.add(digest)
        jobs.append(StageJob(i, reader, digest, files, staging / f"{digest[:24]}-{fingerprint}"))
    return jobs, skipped, failed


def _report_path(error_report: Path | None, out: Path) -> Path:
    """Where the JSON error report goes (default ``<out>.errors.json``); checked before any work."""
    path = Path(error_report) if error_report else out.with_name(out.name + ".errors.json")
    return output_file(path, option="--error-report")


def _update_report(
    path: Path, out: Path, written: list[WrittenEpisode], skipped: list[str], failed: list[TacdataError]
) -> Path | None:
    """Write the report of a run with failures; a clean run removes a stale one (it described the past)."""
    if not failed:
        path.unlink(missing_ok=True)
        return None
    data = {
        "dataset": str(out),
        "written": len(written),
        "skipped": len(skipped),
        "failed": [error.as_dict() for error in failed],
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(data, indent=1))
        tmp.replace(path)
    except OSError as exc:
        raise DatasetError(f"cannot write the error report {path} ({exc.strerror})", file=path) from exc
    return path
