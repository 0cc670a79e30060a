"""The phase analysis on the timeline: ``c_t`` with keyframe drops marked, and the phase strip.

The analysis itself is :func:`tacdata.phases.analyse_episode`; this module only logs its
per-frame arrays (frame ``t`` of the analysis is control step ``t``).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from tacdata.errors import TacdataError
from tacdata.phases import EpisodeAnalysis, PhaseOptions, analyse_episode
from tacdata.schema import RigSchema, default_schema
from tacdata.sources.base import EpisodeReader, StreamKind
from tacdata.view.episode import EPISODE_PHASE_LOG, PLOTS, EpisodeLog
from tacdata.view.series import log_points, log_series, log_strip
from tacdata.view.timeline import FRAME_INDEX, TIMESTAMP, SampleTimes

__all__ = ["PHASE_COLORS", "PHASE_ORDER", "log_analysis", "log_phases"]

#: Strip rows top to bottom, in the order a grasp goes through them.
PHASE_ORDER = ("approach", "transition", "sustained", "between", "post_contact", "none")
PHASE_COLORS: dict[str, tuple[int, int, int]] = {
    "approach": (66, 133, 244),
    "transition": (234, 67, 53),
    "sustained": (52, 168, 83),
    "between": (171, 71, 188),
    "post_contact": (251, 188, 5),
    "none": (158, 158, 158),
}
#: Light grey: ``c_t`` is the line a reader follows, on the viewer's dark plot background.
C_T_COLOR = (235, 235, 235)
C_T = f"{PLOTS}/tactile/c_t"
C_T_DROPPED = f"{PLOTS}/tactile/keyframe_dropped"
PHASE_STRIP = f"{PLOTS}/phase"


def log_phases(
    rec: rr.RecordingStream, reader: EpisodeReader, log: EpisodeLog, *, schema: RigSchema | None = None
) -> bool:
    """Run the phase analysis on a raw episode and log it; ``False`` (with a note) when it cannot run."""
    schema = schema or default_schema()
    if schema.gripper_spec is None:
        log.notes.append(f"phases: schema {schema.name!r} has no gripper, c_t and phases not logged")
        return False
    have = {s.name for s in reader.streams() if s.kind is StreamKind.TACTILE}
    tactile = [s for s in schema.tactile_streams if s in have] or sorted(have)
    if not tactile:
        log.notes.append("phases: no tactile streams, c_t and phases not logged")
        return False
    try:
        analysis = analyse_episode(
            reader,
            options=PhaseOptions(),
            gripper=schema.gripper,
            tactile_streams=tactile,
            fps=log.fps,
            task=log.instruction,
        )
    except TacdataError as exc:
        log.notes.append(f"phases: analysis failed ({exc})")
        return False
    log_analysis(rec, analysis, log)
    return True


def log_analysis(rec: rr.RecordingStream, analysis: EpisodeAnalysis, log: EpisodeLog) -> None:
    """Log an :class:`~tacdata.phases.EpisodeAnalysis` on the episode's control clock."""
    c_t = np.asarray(analysis.c_t, dtype=np.float64)
    n = len(c_t)
    clock = log.clock.head(n) if log.clock is not None else SampleTimes.regular(n, log.fps)
    n = min(n, len(clock))
    valid = np.flatnonzero(np.isfinite(c_t[:n]))
    log.extents[C_T] = log_series(rec, C_T, c_t[valid], _at(clock, valid), names=["c_t"], colors=[C_T_COLOR])
    dropped = np.flatnonzero(np.asarray(analysis.dropped)[:n])
    dropped = dropped[np.isfinite(c_t[dropped])]
    log.extents[C_T_DROPPED] = log_points(
        rec, C_T_DROPPED, c_t[dropped], _at(clock, dropped), name="keyframe (dropped)", color=(234, 67, 53)
    )
    labels = analysis.phase_labels()[:n]
    log.extents.update(
        log_strip(rec, PHASE_STRIP, labels, clock.head(n), colors=PHASE_COLORS, order=PHASE_ORDER)
    )
    _log_ranges(rec, labels, clock, log.fps)
    log.series += [C_T, C_T_DROPPED, PHASE_STRIP]
    holds = ", ".join(f"{s}-{e}" for s, e in analysis.holds) or "none"
    log.notes.append(
        f"phases: {len(analysis.holds)} holds ({holds}); {len(dropped)} of "
        f"{max(0, n - analysis.lag)} candidate frames dropped for keyframes"
    )


def _at(clock: SampleTimes, index: np.ndarray) -> SampleTimes:
    return SampleTimes(clock.frame_index[index], clock.time_ns[index])


def _log_ranges(rec: rr.RecordingStream, labels: list[str], clock: SampleTimes, fps: float) -> None:
    """One text log line at the start of each run of equal labels: ``frames a-b: label``."""
    start = 0
    for i in range(1, len(labels) + 1):
        if i < len(labels) and labels[i] == labels[start]:
            continue
        rec.set_time(FRAME_INDEX, sequence=int(clock.frame_index[start]))
        rec.set_time(TIMESTAMP, duration=np.timedelta64(int(clock.time_ns[start]), "ns"))
        label = labels[start]
        text = f"frames {start}-{i - 1} ({(i - start) / fps:.2f} s): {label}"
        rec.log(EPISODE_PHASE_LOG, rr.TextLog(text, level=label.upper(), color=PHASE_COLORS.get(label)))
        start = i
    rec.reset_time()
