"""Ingest's and phases' own per-episode tasks, mapped through an :class:`Executor`.

No second implementation: staging is :func:`tacdata.ingest.pool` 's ``_stage_job`` (the
function the local process pool runs) and analysis is :func:`tacdata.phases.run.analyse_job`.
A staging task returns only its staging folder (or its error); the driver loads the staged
episode from the shared filesystem, so videos never pass through the executor.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from tacdata.errors import DatasetError, TacdataError
from tacdata.executor.base import Executor
from tacdata.ingest.episode import StagedEpisode
from tacdata.ingest.options import IngestOptions
from tacdata.ingest.pool import Job, ProgressEvent, _as_error, _stage_job
from tacdata.phases.options import PhaseOptions
from tacdata.phases.plan import EpisodeJob
from tacdata.phases.run import Outcome, analyse_job
from tacdata.schema import RigSchema

__all__ = ["analyse_outcomes", "stage_outcomes", "stage_task"]


def stage_task(job: Job, *, schema: RigSchema, options: IngestOptions) -> dict[str, Any]:
    """Stage one episode into ``job.folder``: ``{"folder": ...}``, or the error's context."""
    got = _stage_job(job, schema, options, on_frames=lambda k: None)
    if isinstance(got, StagedEpisode):
        return {"folder": str(got.folder)}
    return got


def stage_outcomes(
    executor: Executor,
    jobs: list[Job],
    schema: RigSchema,
    options: IngestOptions,
    emit: Callable[[ProgressEvent], None],
) -> Iterator[tuple[Job, StagedEpisode | TacdataError]]:
    """Stage jobs through ``executor`` and yield outcomes in source order (as ``run_jobs``)."""
    task = partial(stage_task, schema=schema, options=options)
    for job, got in zip(jobs, executor.map(task, jobs), strict=True):
        if "folder" not in got:
            yield job, _as_error(got)
            continue
        staged = StagedEpisode.load(Path(got["folder"]))
        if staged is None or staged.source_hash != job.source_hash:
            yield (
                job,
                DatasetError(
                    f"staged episode missing from {got['folder']} after its task finished; the "
                    "staging folder must be on a filesystem every node shares (put --out there)",
                    episode=job.reader.episode_id,
                    file=got["folder"],
                ),
            )
            continue
        emit(ProgressEvent("frames", frames=staged.length))
        yield job, staged


def analyse_outcomes(
    executor: Executor, jobs: Sequence[EpisodeJob], *, options: PhaseOptions, decode_threads: bool = False
) -> Iterator[Outcome]:
    """Analyse jobs through ``executor``, in order (as ``iter_outcomes``)."""
    return executor.map(partial(analyse_job, options=options, decode_threads=decode_threads), jobs)
