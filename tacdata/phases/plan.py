"""Which episodes to analyse: sources to readers, the rig's streams, tasks, per-task sampling."""

from __future__ import annotations

import enum
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tacdata.errors import SourceError, TacdataError
from tacdata.phases.dataset import is_dataset, plan_dataset
from tacdata.phases.jobs import DatasetRigOptions, EpisodeFailure, EpisodeJob, PhaseRig, Plan
from tacdata.schema import RigSchema, TaskSpec, default_schema, load_schema
from tacdata.sources.base import EpisodeReader
from tacdata.sources.discovery import discover, no_episodes_error
from tacdata.sources.presence import require_streams

__all__ = [
    "EpisodeFailure",
    "EpisodeJob",
    "PhaseRig",
    "Plan",
    "SamplingRule",
    "plan_sources",
    "resolve_schema",
    "select_per_task",
    "task_of",
]


class SamplingRule(enum.StrEnum):
    """How ``per_task`` draws episodes from each task's sorted episode list of ``L``.

    ``stride`` (the paper's "fixed stride"): every ``max(1, L // n)``-th episode from the
    first, so about ``n`` per task (``L = 121, n = 60``: stride 2, 61 drawn).
    ``exact``: exactly ``min(n, L)``, indices ``floor(i * L / n)`` for ``i < n``.
    """

    STRIDE = "stride"
    EXACT = "exact"


def resolve_schema(schema: RigSchema | str | Path | None) -> RigSchema:
    """A schema object from an object, a YAML path, or ``None`` (the shipped Flexiv schema)."""
    if schema is None:
        return default_schema()
    if isinstance(schema, RigSchema):
        return schema
    return load_schema(schema)


def task_of(metadata: dict[str, Any], spec: TaskSpec, *, episode: str) -> str:
    """The task text of an episode per the schema's task source.

    Raises:
        SourceError: The metadata lacks the task key and the schema gives no default.
    """
    if spec.fixed is not None:
        return spec.fixed
    key = spec.metadata_key or "language_instruction"
    value = metadata.get(key)
    if isinstance(value, str) and value:
        return value
    if spec.default is not None:
        return spec.default
    raise SourceError(
        f"episode metadata has no task text under {key!r}; add it to metadata.json or set the "
        "schema's `task.default`",
        episode=episode,
        stream="metadata",
    )


def plan_sources(
    sources: Sequence[str | Path],
    *,
    schema: RigSchema | str | Path | None = None,
    per_task: int | None = None,
    sampling: SamplingRule = SamplingRule.STRIDE,
    dataset_rig: DatasetRigOptions | None = None,
) -> Plan:
    """Open every source, resolve each episode's task, and sample ``per_task`` episodes per task.

    LeRobot datasets (a folder with ``meta/info.json``) are read through their stored tactile
    video features; anything else goes through :func:`tacdata.sources.discovery.discover`, as
    ingest reads it: a recording that cannot be opened (a truncated or empty MCAP, a damaged
    bag) is a failed episode, and the others are analysed.

    Raises:
        SourceError: A source does not exist, or holds no episode at all.
    """
    plan = Plan()
    raw_rig: PhaseRig | None = None
    rig_schema: RigSchema | None = None
    for src in sources:
        path = Path(src)
        if is_dataset(path):
            plan_dataset(
                path, plan, schema=None if schema is None else resolve_schema(schema), rig=dataset_rig
            )
            continue
        if raw_rig is None or rig_schema is None:
            rig_schema = resolve_schema(schema)
            raw_rig = PhaseRig.from_schema(rig_schema)
        readers = _raw_readers(path, rig_schema, plan)
        # a recording of another rig is refused for the tactile / gripper streams it lacks first
        needed = [v.stream for v in rig_schema.tactile_views] + [rig_schema.gripper.stream]
        for reader in readers:
            try:
                require_streams(reader, rig_schema, needed)
                task = task_of(reader.metadata(), raw_rig.task, episode=reader.episode_id)
            except TacdataError as exc:
                plan.failures.append(EpisodeFailure.of(str(path), reader.episode_id, exc))
                continue
            plan.jobs.append(EpisodeJob(source=str(path), reader=reader, task=task, rig=raw_rig))
    if per_task is not None:
        plan.sampling = sampling_counts(plan.jobs, per_task, rule=sampling)
        plan.jobs = select_per_task(plan.jobs, per_task, rule=sampling)
    return plan


def _raw_readers(path: Path, schema: RigSchema, plan: Plan) -> list[EpisodeReader]:
    """The episodes under a raw source; recordings that do not open become failures of ``plan``."""
    try:
        found = discover(path, schema)
    except TacdataError as exc:
        if not path.is_file():
            raise  # a missing path or a folder with no recording: bad usage, not a bad episode
        plan.failures.append(EpisodeFailure.of(str(path), exc.episode or path.stem, exc))
        return []
    for error in found.failed:
        plan.failures.append(EpisodeFailure.of(str(path), error.episode, error))
    plan.warnings += [f"skipped {item}" for item in found.skipped]
    if not found.readers and not found.failed:
        raise no_episodes_error(path, found, schema)
    return sorted(found.readers, key=lambda r: r.episode_id)


def stride_indices(length: int, n: int, rule: SamplingRule = SamplingRule.STRIDE) -> list[int]:
    """Indices drawn from a task's list of ``length`` episodes (see :class:`SamplingRule`)."""
    if n < 1:
        raise TacdataError(f"per_task must be at least 1 episode, got {n}")
    if rule is SamplingRule.EXACT:
        return list(range(length)) if length <= n else [i * length // n for i in range(n)]
    return list(range(0, length, max(1, length // n)))


def _by_task(jobs: Sequence[EpisodeJob]) -> dict[str, list[EpisodeJob]]:
    by_task: dict[str, list[EpisodeJob]] = {}
    for job in jobs:
        by_task.setdefault(job.task, []).append(job)
    return {t: sorted(js, key=lambda j: (j.source, j.episode)) for t, js in sorted(by_task.items())}


def select_per_task(
    jobs: Sequence[EpisodeJob], n: int, *, rule: SamplingRule = SamplingRule.STRIDE
) -> list[EpisodeJob]:
    """About ``n`` episodes per task from each task's sorted list (:class:`SamplingRule`).

    The result keeps the input order.
    """
    chosen: set[int] = set()
    for ordered in _by_task(jobs).values():
        chosen.update(id(ordered[i]) for i in stride_indices(len(ordered), n, rule))
    return [j for j in jobs if id(j) in chosen]


def sampling_counts(
    jobs: Sequence[EpisodeJob], n: int, *, rule: SamplingRule = SamplingRule.STRIDE
) -> dict[str, dict[str, int]]:
    """Per task: its episodes, the stride (0 for ``exact``) and how many ``n`` draws."""
    out = {}
    for task, ordered in _by_task(jobs).items():
        length = len(ordered)
        stride = max(1, length // n) if rule is SamplingRule.STRIDE else 0
        out[task] = {"episodes": length, "stride": stride, "drawn": len(stride_indices(length, n, rule))}
    return out
