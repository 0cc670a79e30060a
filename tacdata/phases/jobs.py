"""What the diagnostic plans and hands to its per-episode task: rig, jobs, failures, plan."""

from __future__ import annotations

from dataclasses import dataclass, field

from tacdata.errors import SchemaError, TacdataError
from tacdata.schema import GripperSpec, RigSchema, TaskSpec
from tacdata.sources import EpisodeReader

__all__ = ["DatasetRigOptions", "EpisodeFailure", "EpisodeJob", "PhaseRig", "Plan"]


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
    error: TacdataError

    @classmethod
    def of(cls, source: str, episode: str | None, exc: TacdataError) -> EpisodeFailure:
        """Record a library error."""
        return cls(source=source, episode=episode if episode is not None else exc.episode, error=exc)


@dataclass
class Plan:
    """Episodes to analyse, failures found while planning, and warnings for the user.

    ``sampling`` (with ``per_task``): per task, its episodes, the stride and the count drawn.
    """

    jobs: list[EpisodeJob] = field(default_factory=list)
    failures: list[EpisodeFailure] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    sampling: dict[str, dict[str, int]] | None = None


@dataclass(frozen=True)
class DatasetRigOptions:
    """Where the diagnostic finds the gripper and tactile views of a LeRobot dataset that was
    not written by tacdata (no canvas layout in ``meta/info.json``), or overrides what the stored
    layout says.

    Attributes:
        gripper: ``FEATURE`` or ``FEATURE:NAME`` of the gripper width (``observation.state:gripper``);
            the name is one of the feature's ``names`` or a column number.
        gripper_scale_to_m: Factor from the stored value to metres (1.0: stored in metres;
            0.001: millimetres).
        tactile: Video feature keys of the tactile views.
    """

    gripper: str | None = None
    gripper_scale_to_m: float = 1.0
    tactile: tuple[str, ...] = ()
