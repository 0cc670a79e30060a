"""Per-episode phase contrasts and their mean and standard error across episodes.

The episode is the unit: every ratio divides a phase mean by the episode's own mean ``c_t``
(bitrate differs between episodes, so absolute activity is not comparable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tacdata.phases.episode import EpisodeAnalysis
from tacdata.phases.segment import PHASES

__all__ = [
    "EpisodeContrast",
    "PhaseContrast",
    "PhaseSummary",
    "Summary",
    "TaskSummary",
    "episode_contrast",
    "mean_se",
    "median_profile",
    "phase_summaries",
    "summarise",
]

PHASE_LABELS: tuple[str, ...] = tuple(p.label for p in PHASES)


@dataclass(frozen=True)
class PhaseContrast:
    """One phase of one episode, over kept frames.

    Attributes:
        frames: Kept frames in the phase.
        ratio: ``mean(c | phase) / mean(c)``; ``None`` when the phase is absent.
        frame_share: ``|phase| / |kept|`` (0 when absent).
        change_share: ``sum(c | phase) / sum(c)`` (0 when absent).
    """

    frames: int
    ratio: float | None
    frame_share: float | None
    change_share: float | None


@dataclass(frozen=True)
class EpisodeContrast:
    """What the summary needs of one episode (small, picklable, JSON-ready).

    Attributes:
        episode: Episode identifier.
        source: Source it came from.
        task: Task text.
        frames: Analysed frames ``N``.
        candidates: Difference frames before keyframe drops.
        dropped: Candidate frames dropped for keyframe artifacts.
        kept: Difference frames entering the contrasts.
        holds: Number of holds.
        mean_c: Mean ``c_t`` over kept frames (``None`` without kept frames).
        phases: Contrast of each phase label.
        fps: Control rate in Hz used for the finger speed.
        lag: Frame lag of ``c_t``.
        length_mismatch_frames: Longest minus shortest of the views and the gripper stream.
        length_mismatch: Whether that exceeds the run's tolerance (``length_tolerance_s``).
        schema_fps: The rate the schema states (Hz).
        measured_fps: The rate measured from recorded timestamps (Hz), ``None`` without them.
        rate_mismatch: Whether measured and schema rate disagree by more than ``rate_tolerance``.
        intra_only: Views whose every frame is a keyframe (nothing dropped for them).
    """

    episode: str
    source: str
    task: str
    frames: int
    candidates: int
    dropped: int
    kept: int
    holds: int
    mean_c: float | None
    phases: dict[str, PhaseContrast] = field(default_factory=dict)
    fps: float = 30.0
    lag: int = 1
    length_mismatch_frames: int = 0
    length_mismatch: bool = False
    schema_fps: float | None = None
    measured_fps: float | None = None
    rate_mismatch: bool = False
    intra_only: tuple[str, ...] = ()

    @property
    def too_short(self) -> bool:
        """Whether the episode has no difference frame at its lag (shorter than ``lag + 1``)."""
        return self.candidates == 0

    @property
    def analysed(self) -> bool:
        """Whether the episode enters the contrasts (a hold and at least one difference frame)."""
        return self.holds > 0 and not self.too_short

    def warnings(self) -> list[str]:
        """The per-episode warnings: streams of different length, a rate the timestamps contradict."""
        out = []
        if self.length_mismatch:
            out.append(
                f"{self.source} {self.episode}: the tactile views and the gripper stream differ by "
                f"{self.length_mismatch_frames} frames ({self.length_mismatch_frames / self.fps:.2f} s); "
                f"analysed on the shortest ({self.frames} frames), the rest truncated"
            )
        if self.rate_mismatch and self.measured_fps is not None:
            out.append(
                f"{self.source} {self.episode}: the gripper stream's timestamps say "
                f"{self.measured_fps:.2f} Hz but the schema says {self.schema_fps:g} Hz; the finger "
                f"speed used {self.fps:.2f} Hz (--control-rate chooses)"
            )
        return out

    def ratio(self, phase: str) -> float | None:
        """The phase ratio, ``None`` when absent or undefined."""
        pc = self.phases.get(phase)
        return pc.ratio if pc is not None else None


def episode_contrast(analysis: EpisodeAnalysis) -> EpisodeContrast:
    """Phase ratios and shares of one analysed episode (at its primary lag; see
    :meth:`EpisodeAnalysis.at_lag` for the others)."""
    opts = analysis.options
    kept = analysis.kept
    c = analysis.c_t[kept]
    total = float(c.sum()) if len(c) else 0.0
    mean_c = total / len(c) if len(c) else None
    phases: dict[str, PhaseContrast] = {}
    if analysis.has_holds and not analysis.too_short:
        labels = analysis.phase[kept]
        for p in PHASES:
            mask = labels == p
            n = int(mask.sum())
            share = n / len(c) if len(c) else None
            if n and mean_c:
                ratio: float | None = float(c[mask].mean()) / mean_c
            else:
                ratio = None
            change = float(c[mask].sum()) / total if total > 0 else None
            phases[p.label] = PhaseContrast(frames=n, ratio=ratio, frame_share=share, change_share=change)
    return EpisodeContrast(
        episode=analysis.episode,
        source=analysis.source,
        task=analysis.task,
        frames=analysis.frames,
        candidates=analysis.candidates,
        dropped=analysis.dropped_frames,
        kept=analysis.kept_frames,
        holds=len(analysis.holds),
        mean_c=mean_c,
        phases=phases,
        fps=analysis.fps,
        lag=analysis.lag,
        length_mismatch_frames=analysis.length_mismatch_frames,
        length_mismatch=analysis.length_mismatch_frames > opts.length_tolerance_s * analysis.fps,
        schema_fps=analysis.schema_fps,
        measured_fps=analysis.measured_fps,
        rate_mismatch=_rate_mismatch(analysis),
        intra_only=analysis.intra_only,
    )


def _rate_mismatch(analysis: EpisodeAnalysis) -> bool:
    measured, stated = analysis.measured_fps, analysis.schema_fps
    if measured is None or stated is None:
        return False
    return abs(measured - stated) > analysis.options.rate_tolerance * stated


def mean_se(values: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and standard error ``std(ddof=1) / sqrt(n)``; ``None`` where undefined."""
    if not values:
        return None, None
    arr = np.asarray(values, dtype=np.float64)
    mean = float(arr.mean())
    se = float(arr.std(ddof=1) / math.sqrt(len(arr))) if len(arr) > 1 else None
    return mean, se


@dataclass(frozen=True)
class PhaseSummary:
    """One phase across episodes."""

    ratio_mean: float | None
    ratio_se: float | None
    frame_share_mean: float | None
    change_share_mean: float | None
    episodes: int


@dataclass(frozen=True)
class TaskSummary:
    """One task across its episodes: the transition ratio, and every phase's contrasts."""

    episodes: int
    transition_ratio_mean: float | None
    transition_ratio_se: float | None
    phases: dict[str, PhaseSummary] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``per_task`` entries of ``summary.json``)."""
        return {
            "episodes": self.episodes,
            "transition_ratio_mean": self.transition_ratio_mean,
            "transition_ratio_se": self.transition_ratio_se,
            "phases": {name: vars(p).copy() for name, p in self.phases.items()},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TaskSummary:
        """Rebuild from JSON."""
        phases = {k: PhaseSummary(**v) for k, v in (data.get("phases") or {}).items()}
        return cls(
            episodes=data["episodes"],
            transition_ratio_mean=data["transition_ratio_mean"],
            transition_ratio_se=data["transition_ratio_se"],
            phases=phases,
        )


@dataclass(frozen=True)
class Summary:
    """The content of ``summary.json`` (every key of the contract, ``None`` where undefined)."""

    lag: int
    episodes: int
    episodes_without_hold: int
    frames: int
    keyframe_dropped_fraction: float | None
    phases: dict[str, PhaseSummary]
    transition_gt_sustained_fraction: float | None
    transition_gt_approach_fraction: float | None
    per_task: dict[str, TaskSummary]
    episodes_too_short: int = 0
    episodes_length_mismatch: int = 0
    episodes_rate_mismatch: int = 0
    episodes_failed: int = 0
    intra_only_views: tuple[str, ...] = ()
    sampling: dict[str, dict[str, int]] | None = None
    by_lag: dict[int, Summary] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The summary in the exact JSON form of ``summary.json``."""
        out = self._lag_dict()
        out.update(
            {
                "episodes_length_mismatch": self.episodes_length_mismatch,
                "episodes_rate_mismatch": self.episodes_rate_mismatch,
                "episodes_failed": self.episodes_failed,
                "intra_only_views": list(self.intra_only_views),
                "sampling": self.sampling,
                "by_lag": {str(k): s._lag_dict() for k, s in (self.by_lag or {self.lag: self}).items()},
            }
        )
        return out

    def _lag_dict(self) -> dict[str, Any]:
        """The keys that depend on the lag (one entry of ``by_lag``)."""
        return {
            "lag": self.lag,
            "episodes": self.episodes,
            "episodes_without_hold": self.episodes_without_hold,
            "frames": self.frames,
            "keyframe_dropped_fraction": self.keyframe_dropped_fraction,
            "phases": {name: vars(p).copy() for name, p in self.phases.items()},
            "transition_gt_sustained_fraction": self.transition_gt_sustained_fraction,
            "transition_gt_approach_fraction": self.transition_gt_approach_fraction,
            "per_task": {task: t.to_dict() for task, t in self.per_task.items()},
            "episodes_too_short": self.episodes_too_short,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Summary:
        """Rebuild a summary from ``summary.json``."""
        # entries of by_lag hold no by_lag of their own
        by_lag = {int(k): cls.from_dict(v) for k, v in (data.get("by_lag") or {}).items()}
        return cls(
            episodes_too_short=data.get("episodes_too_short", 0),
            episodes_length_mismatch=data.get("episodes_length_mismatch", 0),
            episodes_rate_mismatch=data.get("episodes_rate_mismatch", 0),
            episodes_failed=data.get("episodes_failed", 0),
            intra_only_views=tuple(data.get("intra_only_views") or ()),
            sampling=data.get("sampling"),
            by_lag=by_lag,
            lag=data["lag"],
            episodes=data["episodes"],
            episodes_without_hold=data["episodes_without_hold"],
            frames=data["frames"],
            keyframe_dropped_fraction=data["keyframe_dropped_fraction"],
            phases={k: PhaseSummary(**v) for k, v in data["phases"].items()},
            transition_gt_sustained_fraction=data["transition_gt_sustained_fraction"],
            transition_gt_approach_fraction=data["transition_gt_approach_fraction"],
            per_task={k: TaskSummary.from_dict(v) for k, v in data["per_task"].items()},
        )


def summarise(contrasts: Sequence[EpisodeContrast], *, lag: int) -> Summary:
    """Reduce per-episode contrasts to the summary (episodes without a hold, or shorter than
    the lag, are counted only)."""
    analysed = [c for c in contrasts if c.analysed]
    too_short = sum(c.too_short for c in contrasts)
    candidates = sum(c.candidates for c in contrasts)
    dropped = sum(c.dropped for c in contrasts)
    per_task = {}
    for task in sorted({c.task for c in analysed}):
        of_task = [c for c in analysed if c.task == task]
        task_phases = phase_summaries(of_task)
        tr = task_phases["transition"]
        per_task[task] = TaskSummary(
            episodes=len(of_task),
            transition_ratio_mean=tr.ratio_mean,
            transition_ratio_se=tr.ratio_se,
            phases=task_phases,
        )
    return Summary(
        lag=lag,
        episodes=len(analysed),
        episodes_without_hold=len(contrasts) - len(analysed) - too_short,
        episodes_too_short=too_short,
        frames=sum(c.kept for c in analysed),
        keyframe_dropped_fraction=dropped / candidates if candidates else None,
        phases=phase_summaries(analysed),
        transition_gt_sustained_fraction=_beats(analysed, "transition", "sustained"),
        transition_gt_approach_fraction=_beats(analysed, "transition", "approach"),
        per_task=per_task,
        episodes_length_mismatch=sum(c.length_mismatch for c in contrasts),
        episodes_rate_mismatch=sum(c.rate_mismatch for c in contrasts),
        intra_only_views=tuple(sorted({v for c in contrasts for v in c.intra_only})),
    )


def phase_summaries(analysed: Sequence[EpisodeContrast]) -> dict[str, PhaseSummary]:
    """Mean and SE of every phase's ratio, and mean shares, over episodes with a hold."""
    phases = {}
    for label in PHASE_LABELS:
        ratios = [r for c in analysed if (r := c.ratio(label)) is not None]
        mean, se = mean_se(ratios)
        frame_shares = [s for c in analysed if (s := c.phases[label].frame_share) is not None]
        change_shares = [s for c in analysed if (s := c.phases[label].change_share) is not None]
        phases[label] = PhaseSummary(
            ratio_mean=mean,
            ratio_se=se,
            frame_share_mean=mean_se(frame_shares)[0],
            change_share_mean=mean_se(change_shares)[0],
            episodes=len(ratios),
        )
    return phases


def _beats(contrasts: Sequence[EpisodeContrast], high: str, low: str) -> float | None:
    """Fraction of episodes, among those with both ratios, whose ``high`` ratio exceeds ``low``."""
    pairs = [
        (a, b) for c in contrasts if (a := c.ratio(high)) is not None and (b := c.ratio(low)) is not None
    ]
    if not pairs:
        return None
    return sum(a > b for a, b in pairs) / len(pairs)


def median_profile(contrasts: Sequence[EpisodeContrast]) -> int | None:
    """Index of the episode whose per-phase ratio profile is closest to the median profile.

    The median profile is the per-phase median ratio over the episodes that have the phase;
    distance is Euclidean over the phases the median defines. Episodes lacking one of those
    phases are chosen only when no episode has them all; ties go to the first episode.
    Returns ``None`` when no episode has a ratio.
    """
    analysed = [i for i, c in enumerate(contrasts) if c.analysed]
    median: dict[str, float] = {}
    for label in PHASE_LABELS:
        values = [r for i in analysed if (r := contrasts[i].ratio(label)) is not None]
        if values:
            median[label] = float(np.median(values))
    if not median:
        return None

    def key(i: int) -> tuple[int, float]:
        c = contrasts[i]
        missing = sum(c.ratio(p) is None for p in median)
        dist = math.sqrt(sum((r - m) ** 2 for p, m in median.items() if (r := c.ratio(p)) is not None))
        return missing, dist

    return min(analysed, key=key)
