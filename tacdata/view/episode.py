"""Entity paths shared by the loggers and the blueprint, and what one logged episode holds."""

from __future__ import annotations

from dataclasses import dataclass, field

from tacdata.view.series import SeriesExtent
from tacdata.view.timeline import SampleTimes
from tacdata.view.video import VideoLog

__all__ = [
    "CANVAS",
    "EPISODE_METADATA",
    "EPISODE_PHASE_LOG",
    "EPISODE_TASK",
    "PLOTS",
    "TACTILE",
    "VISUAL",
    "EpisodeLog",
]

VISUAL = "visual"
TACTILE = "tactile"
CANVAS = "canvas"
PLOTS = "plots"
EPISODE_TASK = "episode/task"
EPISODE_METADATA = "episode/metadata"
EPISODE_PHASE_LOG = "episode/phases"
#: Plot groups in the order the blueprint stacks them (entity ``plots/<group>/...``).
PLOT_GROUPS = ("gripper", "joints", "eef", "tactile", "phase")


@dataclass
class EpisodeLog:
    """What was logged for one episode (for blueprints, reports and tests).

    Attributes:
        episode: Episode identifier.
        frames: Control steps of the episode.
        fps: Control rate in Hz.
        instruction: Task instruction, empty when unknown.
        videos: One entry per video entity.
        series: Entity paths of the time series logged, in logging order.
        notes: Things a person should know (frame count mismatches, missing streams).
        unshown: Streams that could not be shown, each with why (the rest of the episode is).
        clock: Where each control step sits on the timelines (``None``: no numeric stream).
        extents: Value range and legend size of each plotted entity (sizes the plot axes).
    """

    episode: str
    frames: int
    fps: float
    instruction: str = ""
    videos: list[VideoLog] = field(default_factory=list)
    series: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    unshown: dict[str, str] = field(default_factory=dict)
    clock: SampleTimes | None = None
    extents: dict[str, SeriesExtent] = field(default_factory=dict)

    def video_entities(self, root: str) -> list[str]:
        """Video entity paths under ``root`` (``visual``, ``tactile`` or ``canvas``)."""
        return [v.entity for v in self.videos if v.entity == root or v.entity.startswith(root + "/")]

    def plot_groups(self) -> list[str]:
        """Plot groups that hold at least one series, in blueprint order."""
        have = {s.split("/")[1] for s in self.series if s.startswith(PLOTS + "/")}
        return [g for g in PLOT_GROUPS if g in have] + sorted(have - set(PLOT_GROUPS))
