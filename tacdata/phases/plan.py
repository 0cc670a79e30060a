"""Which episodes to analyse: sources to readers, the rig's streams, tasks, per-task sampling."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacdata.errors import SchemaError, SourceError, TacdataError
from tacdata.schema import GripperSpec, RigSchema, TaskSpec, default_schema, load_schema
from tacdata.sources import EpisodeReader, open_episodes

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


@dataclass(frozen=True)
class PhaseRig:
    """What the diagnostic needs of a rig: gripper width, tactile views, control rate, task.

    Attributes:
        gripper: The measured gripper width stream, column and scale.
        tactile_streams: Reader names of the tactile views.
        fps: Control rate in Hz.
        task: Where the task text comes from.
    """

    gripper: GripperSpec
    tactile_streams: tuple[str, ...]
    fps: float
    task: TaskSpec = field(default_factory=TaskSpec)

    @classmethod
    def from_schema(cls, schema: RigSchema) -> PhaseRig:
        """The rig of a schema: its gripper section, every tactile view, its fps and task."""
        tactile = tuple(v.key for v in schema.tactile_views)
        if not tactile:
            raise SchemaError(
                f"schema {schema.name!r} declares no tactile view; add one under `views` with kind tactile",
                file=schema.path,
            )
        return cls(gripper=schema.gripper, tactile_streams=tactile, fps=float(schema.fps), task=schema.task)


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to analyse (picklable: it travels to worker processes)."""

    source: str
    reader: EpisodeReader
    task: str
    rig: PhaseRig

    @property
    def episode(self) -> str:
        """Episode identifier."""
        return self.reader.episode_id


@dataclass(frozen=True)
class EpisodeFailure:
    """An episode that could not be analysed, with the error's context."""

    source: str
    episode: str | None
    error: dict[str, Any]

    @classmethod
    def of(cls, source: str, episode: str | None, exc: TacdataError) -> EpisodeFailure:
        """Record a library error."""
        return cls(
            source=source, episode=episode if episode is not None else exc.episode, error=exc.context()
        )


@dataclass
class Plan:
    """Episodes to analyse, failures found while planning, and warnings for the user."""

    jobs: list[EpisodeJob] = field(default_factory=list)
    failures: list[EpisodeFailure] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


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
    from tacdata.phases.dataset import is_dataset, plan_dataset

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
