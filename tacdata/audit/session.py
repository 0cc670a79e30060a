"""Session-level flags: what needs every episode (the session median delay of each view) and
the per-episode rules, applied once all episodes are audited."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tacdata.audit.episode import EpisodeAudit
from tacdata.audit.options import AuditOptions
from tacdata.audit.streams import StreamTiming
from tacdata.phases.options import PhaseOptions

__all__ = ["EpisodeFlags", "flag_episodes", "session_delays"]

#: The gripper stream's name in flags (the tactile views go by their stream names).
GRIPPER = "gripper"


@dataclass(frozen=True)
class EpisodeFlags:
    """The audit of one episode and every flag raised on it.

    Attributes:
        audit: The episode's measurements.
        run_index: Position of the episode in the run (``episode_index`` of the parquet tables).
        delay_outliers: Views whose delay departs from the session median by more than the threshold.
        views_disagree: The views' delays differ from each other by more than the threshold.
        dead: Views that rose above their noise floor at no hold.
        frozen: Views that repeat identical frames for longer than ``frozen_s``.
        no_contact: Holds, but transition activity not above the approach level.
        length_mismatch: Views and gripper stream differ by more than ``length_tolerance_s``.
        rate_mismatch: Streams whose measured rate disagrees with the schema's by more than
            ``rate_tolerance``.
        drop_bursts: Streams with a gap of ``drop_burst_frames`` missing frames or more.
        jittery: Streams whose period jitter exceeds ``jitter_fraction`` of the period.
    """

    audit: EpisodeAudit
    run_index: int
    delay_outliers: tuple[str, ...] = ()
    views_disagree: bool = False
    dead: tuple[str, ...] = ()
    frozen: tuple[str, ...] = ()
    no_contact: bool = False
    length_mismatch: bool = False
    rate_mismatch: tuple[str, ...] = ()
    drop_bursts: tuple[str, ...] = ()
    jittery: tuple[str, ...] = ()
    session_delay: dict[str, float | None] = field(default_factory=dict)

    @property
    def episode_index(self) -> int:
        """The index an exclusion list names: the dataset's ``episode_index``, else the run's."""
        return self.audit.dataset_index if self.audit.dataset_index is not None else self.run_index

    def reasons(self) -> list[str]:
        """Every flag as a short phrase (empty: nothing found)."""
        out = []
        for view in self.delay_outliers:
            d = self.audit.views[view].delay_frames
            med = self.session_delay.get(view)
            out.append(f"tactile delay of {view} {d:+.1f} frames vs session median {med:+.1f}")
        if self.views_disagree:
            delays = ", ".join(
                f"{v} {a.delay_frames:+.1f}"
                for v, a in self.audit.views.items()
                if a.delay_frames is not None
            )
            out.append(f"tactile views disagree ({delays} frames)")
        out += [f"dead view {v}" for v in self.dead]
        out += [
            f"frozen view {v} ({self.audit.views[v].longest_repeat_s:.1f} s repeated)" for v in self.frozen
        ]
        if self.no_contact:
            out.append("no contact: transition activity not above approach level")
        if self.length_mismatch:
            out.append(f"streams differ by {self.audit.length_mismatch_frames} frames")
        out += [f"rate of {s} disagrees with the schema" for s in self.rate_mismatch]
        out += [f"dropped-frame burst in {s}" for s in self.drop_bursts]
        out += [f"timestamp jitter in {s}" for s in self.jittery]
        return out

    @property
    def flagged(self) -> bool:
        """Whether any flag is raised."""
        return bool(self.reasons())


def session_delays(audits: Sequence[EpisodeAudit]) -> dict[tuple[str, str], float | None]:
    """Median delay of each ``(source, view)`` over the episodes where the view has one."""
    values: dict[tuple[str, str], list[float]] = {}
    for a in audits:
        for view, v in a.views.items():
            values.setdefault((a.source, view), [])
            if v.delay_frames is not None and not v.dead:
                values[(a.source, view)].append(v.delay_frames)
    return {k: float(np.median(v)) if v else None for k, v in values.items()}


def flag_episodes(
    audits: Sequence[EpisodeAudit], *, options: AuditOptions, phase_options: PhaseOptions
) -> list[EpisodeFlags]:
    """Apply every rule to every episode (``audits`` in run order)."""
    medians = session_delays(audits)
    thr = options.delay_threshold_frames
    out = []
    for i, a in enumerate(audits):
        session = {view: medians.get((a.source, view)) for view in a.views}
        outliers = tuple(
            view
            for view, v in a.views.items()
            if v.delay_frames is not None
            and (med := session[view]) is not None
            and abs(v.delay_frames - med) > thr
        )
        delays = [v.delay_frames for v in a.views.values() if v.delay_frames is not None]
        streams: dict[str, StreamTiming] = {GRIPPER: a.gripper, **{k: v.timing for k, v in a.views.items()}}
        out.append(
            EpisodeFlags(
                audit=a,
                run_index=i,
                delay_outliers=outliers,
                views_disagree=len(delays) > 1 and max(delays) - min(delays) > thr,
                dead=tuple(view for view, v in a.views.items() if v.dead),
                frozen=tuple(view for view, v in a.views.items() if v.frozen),
                no_contact=a.no_contact,
                length_mismatch=a.length_mismatch_frames > phase_options.length_tolerance_s * a.fps,
                rate_mismatch=tuple(
                    s
                    for s, t in streams.items()
                    if t.rate_hz is not None
                    and a.schema_fps
                    and abs(t.rate_hz - a.schema_fps) > phase_options.rate_tolerance * a.schema_fps
                ),
                drop_bursts=tuple(
                    s for s, t in streams.items() if t.longest_gap_frames >= options.drop_burst_frames
                ),
                jittery=tuple(
                    s
                    for s, t in streams.items()
                    if t.jitter_ms is not None
                    and t.period_ms is not None
                    and t.jitter_ms > options.jitter_fraction * t.period_ms
                ),
                session_delay=session,
            )
        )
    return out
