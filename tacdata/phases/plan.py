"""Which episodes to analyse: sources to readers, the rig's streams, tasks, per-task sampling."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tacdata.errors import SourceError, TacdataError
from tacdata.phases.dataset import is_dataset, plan_dataset
from tacdata.phases.jobs import EpisodeFailure, EpisodeJob, PhaseRig, Plan
from tacdata.schema import RigSchema, TaskSpec, default_schema, load_schema
from tacdata.sources import open_episodes

__all__ = [
    "EpisodeFailure",
    "EpisodeJob",
    "PhaseRig",
    "Plan",
    "plan_sources",
    "resolve_schema",
    "select_per_task",
    "task_of",
]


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
) -> Plan:
    """Open every source, resolve each episode's task, and sample ``per_task`` episodes per task.

    LeRobot datasets (a folder with ``meta/info.json``) are read through their stored tactile
    video features; anything else goes through :func:`tacdata.sources.open_episodes`.
    """
    plan = Plan()
    raw_rig: PhaseRig | None = None
    rig_schema: RigSchema | None = None
    for src in sources:
        path = Path(src)
        if is_dataset(path):
            plan_dataset(path, plan, schema=None if schema is None else resolve_schema(schema))
            continue
        if raw_rig is None:
            rig_schema = resolve_schema(schema)
            raw_rig = PhaseRig.from_schema(rig_schema)
        readers = sorted(open_episodes(path, schema=rig_schema), key=lambda r: r.episode_id)
        for reader in readers:
            try:
                task = task_of(reader.metadata(), raw_rig.task, episode=reader.episode_id)
            except TacdataError as exc:
                plan.failures.append(EpisodeFailure.of(str(path), reader.episode_id, exc))
                continue
            plan.jobs.append(EpisodeJob(source=str(path), reader=reader, task=task, rig=raw_rig))
    if per_task is not None:
        plan.jobs = select_per_task(plan.jobs, per_task)
    return plan


def select_per_task(jobs: Sequence[EpisodeJob], n: int) -> list[EpisodeJob]:
    """About ``n`` episodes per task, at a fixed stride ``len / n`` through each task's sorted list.

    A task with ``L > n`` episodes keeps indices ``floor(i * L / n)`` for ``i < n``; a task with
    at most ``n`` keeps all. The result keeps the input order.
    """
    if n < 1:
        raise TacdataError(f"per_task must be at least 1 episode, got {n}")
    by_task: dict[str, list[EpisodeJob]] = {}
    for job in jobs:
        by_task.setdefault(job.task, []).append(job)
    chosen: set[int] = set()
    for task_jobs in by_task.values():
        ordered = sorted(task_jobs, key=lambda j: (j.source, j.episode))
        if len(ordered) > n:
            ordered = [ordered[i * len(ordered) // n] for i in range(n)]
        chosen.update(id(j) for j in ordered)
    return [j for j in jobs if id(j) in chosen]
