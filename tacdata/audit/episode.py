"""Audit one analysed episode: per-view delay, health, stream timing and bitrate.

:func:`audit_episode` runs in the same worker right after :func:`tacdata.phases.analyse_episode`
and reads only that analysis (the one decode) and the reader's stream list; the session-level
flags, which need every episode, are :mod:`tacdata.audit.session`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tacdata.audit.delay import clean_differences, hold_onsets
from tacdata.audit.options import AuditOptions
from tacdata.audit.sensor import contact_imprints, contact_levels, is_dead, longest_repeat
from tacdata.audit.streams import StreamTiming, stream_bitrate_kbps, stream_timing
from tacdata.phases.episode import EpisodeAnalysis
from tacdata.sources.base import EpisodeReader

__all__ = ["EpisodeAudit", "ViewAudit", "audit_episode"]


@dataclass(frozen=True)
class ViewAudit:
    """One tactile view of one episode.

    Attributes:
        onsets: Onset minus hold start (frames) at each hold; ``None`` where no sustained rise.
        delay_frames: Median of the onsets; ``None`` without one.
        delay_ms: The same in milliseconds at the episode's control rate.
        dead: The view had holds and none of them changed its image beyond ``dead_level``
            (:func:`~tacdata.audit.sensor.is_dead`); it then has no delay.
        imprint_levels: The largest change of the view's image across a hold (8-bit levels).
        longest_repeat_s: Longest run of identical consecutive decoded frames (seconds).
        frozen: That run is longer than ``frozen_s``.
        timing: The view's recorded frame times.
        bitrate_kbps: Average bitrate of its encoded stream, ``None`` when not one stream.
    """

    onsets: tuple[int | None, ...]
    delay_frames: float | None
    delay_ms: float | None
    dead: bool
    imprint_levels: float | None
    longest_repeat_s: float
    frozen: bool
    timing: StreamTiming
    bitrate_kbps: float | None


@dataclass(frozen=True)
class EpisodeAudit:
    """What the audit measured in one episode (small and picklable: it returns from workers).

    Attributes:
        source: The source the episode came from.
        episode: Episode identifier.
        task: Task text.
        dataset_index: The LeRobot ``episode_index`` for dataset sources, else ``None``.
        fps: Control rate the analysis used (Hz).
        schema_fps: The rate the schema states (Hz).
        holds: Holds found.
        frames: Analysed frames.
        length_mismatch_frames: Longest minus shortest of the views and the gripper stream.
        transition_level: Mean ``c_t`` over kept transition frames, the phase labels shifted by
            the episode's measured tactile delay (a late sensor still shows its contacts).
        approach_level: Mean ``c_t`` over kept approach frames (shifted alike).
        views: Per tactile view.
        gripper: The gripper stream's recorded timing.
    """

    source: str
    episode: str
    task: str
    dataset_index: int | None
    fps: float
    schema_fps: float | None
    holds: int
    frames: int
    length_mismatch_frames: int
    transition_level: float | None
    approach_level: float | None
    views: dict[str, ViewAudit] = field(default_factory=dict)
    gripper: StreamTiming = field(default_factory=lambda: StreamTiming(frames=0))

    @property
    def no_contact(self) -> bool:
        """Holds, but transition activity not above the approach level."""
        if not self.holds or self.transition_level is None or self.approach_level is None:
            return False
        return self.transition_level <= self.approach_level


def audit_episode(analysis: EpisodeAnalysis, reader: EpisodeReader, options: AuditOptions) -> EpisodeAudit:
    """Everything the audit measures in one episode, from its analysis (no second decode)."""
    n = analysis.frames
    fps = analysis.fps
    views: dict[str, ViewAudit] = {}
    for view in analysis.views:
        intra = view.stream in analysis.intra_only
        diff = clean_differences(
            view.diffs[1], view.keyframe, intra_only=intra, guard=options.keyframe_guard_frames
        )
        imprints = (
            contact_imprints(view.thumbnails, analysis.holds, before=options.onset_before_frames)
            if view.thumbnails is not None
            else []
        )
        dead = is_dead(imprints, dead_level=options.dead_level)
        onsets = () if dead else tuple(hold_onsets(diff[:n], analysis.phase, analysis.holds, options))
        found = [o for o in onsets if o is not None]
        delay = float(np.median(found)) if found else None
        repeat = longest_repeat(view.diffs[1], view.keyframe & ~intra) / fps if fps else 0.0
        duration = view.frames / fps if fps else 0.0
        views[view.stream] = ViewAudit(
            onsets=onsets,
            delay_frames=delay,
            delay_ms=None if delay is None else 1000.0 * delay / fps,
            dead=dead,
            imprint_levels=max(imprints) if imprints else None,
            longest_repeat_s=repeat,
            frozen=repeat > options.frozen_s,
            timing=stream_timing(view.times_ns, view.frames),
            bitrate_kbps=stream_bitrate_kbps(reader, view.stream, duration),
        )
    delays = [v.delay_frames for v in views.values() if v.delay_frames is not None]
    shift = round(float(np.median(delays))) if delays else 0
    transition, approach = contact_levels(analysis.c_t, analysis.kept, analysis.phase, shift=shift)
    index = getattr(reader, "index", None)
    return EpisodeAudit(
        source=analysis.source,
        episode=analysis.episode,
        task=analysis.task,
        dataset_index=index if isinstance(index, int) else None,
        fps=fps,
        schema_fps=analysis.schema_fps,
        holds=len(analysis.holds),
        frames=n,
        length_mismatch_frames=analysis.length_mismatch_frames,
        transition_level=transition,
        approach_level=approach,
        views=views,
        gripper=stream_timing(analysis.numeric_times_ns, analysis.numeric_frames),
    )
