"""Analyse one episode: tactile activity, keyframe drops and phases, as a pure function.

:func:`analyse_episode` reads only through the :class:`~tacdata.sources.EpisodeReader`
interface and returns plain arrays, so it runs the same in-process, in a process pool or as
a Ray task.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tacdata.errors import SourceError
from tacdata.malloc import keep_freed_memory
from tacdata.phases.activity import Activity, ViewActivity, combine_views, view_activity
from tacdata.phases.options import ControlRate, PhaseOptions
from tacdata.phases.segment import Movement, Phase, segment
from tacdata.schema import GripperSpec
from tacdata.sources.base import EpisodeReader, Frame, Table
from tacdata.video.ffmpeg_log import ffmpeg_quiet

__all__ = ["EpisodeAnalysis", "analyse_episode", "measured_rate_hz", "read_width_mm"]


@dataclass(frozen=True)
class EpisodeAnalysis:
    """Per-frame results of the Q2 diagnostic for one episode (``N`` analysed frames).

    Attributes:
        episode: Episode identifier from the reader.
        source: The source (raw root or dataset) the episode came from.
        task: Task text (the episode's instruction).
        fps: Control rate in Hz used for the finger speed.
        options: The thresholds the analysis ran with.
        c_t: ``(N,)`` float64 tactile activity (8-bit units); NaN for ``t < lag``.
        kept: ``(N,)`` bool frames that enter the contrasts (``t >= lag``, no keyframe drop).
        dropped: ``(N,)`` bool candidate frames dropped for a keyframe in ``[t-lag, t]``.
        phase: ``(N,)`` int8 :class:`~tacdata.phases.segment.Phase` codes.
        width_mm: ``(N,)`` measured gripper width in millimetres.
        filtered_mm: ``(N,)`` median-filtered width in millimetres.
        holds: Holds as ``(s, e)`` frame ranges, ``e`` exclusive.
        movements: Every gripper movement found, kept or discarded.
        keyframes: Keyframe indices of each tactile view within the analysed frames.
        view_frames: Decoded frames of each tactile view.
        numeric_frames: Rows of the gripper stream.
        schema_fps: The rate the schema (or dataset) states, in Hz.
        measured_fps: The rate measured from the gripper stream's recorded timestamps
            (``None`` without timestamps).
        other_lags: Activity at every further lag of ``options.extra_lags``, from the same
            decode (:meth:`at_lag` turns one into a whole analysis).
        views: Each tactile view's own differences (lag 1 and the run's lags), keyframe flags
            and recorded frame times, untruncated: what the audit reads.
        numeric_times_ns: Recorded times of the gripper stream's rows, or ``None``.
        intra_only: Views whose every frame is a keyframe (no keyframe artifact to drop).
        audit: What :mod:`tacdata.audit` found in the episode, when the run audits.
    """

    episode: str
    source: str
    task: str
    fps: float
    options: PhaseOptions
    c_t: np.ndarray
    kept: np.ndarray
    dropped: np.ndarray
    phase: np.ndarray
    width_mm: np.ndarray
    filtered_mm: np.ndarray
    holds: tuple[tuple[int, int], ...]
    movements: tuple[Movement, ...]
    keyframes: dict[str, list[int]]
    view_frames: dict[str, int]
    numeric_frames: int
    schema_fps: float | None = None
    measured_fps: float | None = None
    other_lags: dict[int, Activity] = field(default_factory=dict)
    views: tuple[ViewActivity, ...] = ()
    numeric_times_ns: np.ndarray | None = None
    intra_only: tuple[str, ...] = ()
    audit: Any = None

    @property
    def frames(self) -> int:
        """Analysed length ``N`` (shortest view and numeric length)."""
        return len(self.c_t)

    @property
    def lag(self) -> int:
        """Frame lag of ``c_t``."""
        return self.options.lag

    @property
    def candidates(self) -> int:
        """Difference frames before keyframe drops (``t >= lag``)."""
        return max(0, self.frames - self.lag)

    @property
    def dropped_frames(self) -> int:
        """Candidate frames dropped for keyframe artifacts."""
        return int(self.dropped.sum())

    @property
    def kept_frames(self) -> int:
        """Difference frames that enter the contrasts."""
        return int(self.kept.sum())

    @property
    def has_holds(self) -> bool:
        """Whether the episode has at least one hold (otherwise it is excluded)."""
        return bool(self.holds)

    @property
    def length_mismatch_frames(self) -> int:
        """Longest minus shortest of the tactile views and the gripper stream (frames)."""
        lengths = [self.numeric_frames, *self.view_frames.values()]
        return max(lengths) - min(lengths)

    @property
    def too_short(self) -> bool:
        """Whether the episode has no difference frame at its lag (``N <= lag``)."""
        return self.candidates == 0

    def at_lag(self, lag: int) -> EpisodeAnalysis:
        """This episode's analysis at another of the run's lags (same phases, same decode)."""
        if lag == self.options.lag:
            return self
        act = self.other_lags.get(lag)
        if act is None:
            raise KeyError(f"lag {lag} was not analysed (lags: {', '.join(map(str, self.options.lags))})")
        return replace(
            self,
            options=replace(self.options, lag=lag, extra_lags=()),
            c_t=act.c_t,
            kept=act.kept,
            dropped=act.dropped,
            other_lags={},
        )

    def phase_labels(self) -> list[str]:
        """Phase of each frame as its file label (``approach`` ... ``between``, ``none``)."""
        names = {int(p): p.label for p in Phase}
        return [names[int(v)] for v in self.phase]


def read_width_mm(reader: EpisodeReader, gripper: GripperSpec) -> np.ndarray:
    """The measured gripper width of an episode in millimetres.

    Raises:
        SourceError: The gripper stream or column is missing.
    """
    return read_width_mm_from(reader.read_table(gripper.key), gripper, episode=reader.episode_id)


def read_width_mm_from(table: Table, gripper: GripperSpec, *, episode: str) -> np.ndarray:
    """The gripper width in millimetres from an already read table (see :func:`read_width_mm`)."""
    if gripper.column not in table.columns:
        have = ", ".join(table.columns) or "none"
        raise SourceError(
            f"gripper column {gripper.column!r} not found (columns: {have}); set the schema's "
            "`gripper.column`",
            episode=episode,
            stream=gripper.key,
            file=table.path,
        )
    return np.asarray(table.columns[gripper.column], dtype=np.float64) * gripper.scale_to_mm


def measured_rate_hz(times_ns: np.ndarray | None) -> float | None:
    """The rate of a stream from its recorded times: ``1 / median(period)``.

    The median period ignores dropped samples and jitter; ``None`` with fewer than two
    increasing times.
    """
    if times_ns is None or len(times_ns) < 2:
        return None
    periods = np.diff(np.asarray(times_ns, dtype=np.int64))
    periods = periods[periods > 0]
    if len(periods) == 0:
        return None
    return 1e9 / float(np.median(periods))


def choose_rate(schema_fps: float, measured: float | None, options: PhaseOptions) -> float:
    """The control rate the speed uses, per ``options.control_rate``."""
    if measured is None or options.control_rate is ControlRate.SCHEMA:
        return schema_fps
    if options.control_rate is ControlRate.MEASURED:
        return measured
    return measured if abs(measured - schema_fps) > options.rate_tolerance * schema_fps else schema_fps


def analyse_episode(
    reader: EpisodeReader,
    *,
    options: PhaseOptions,
    gripper: GripperSpec,
    tactile_streams: Sequence[str],
    fps: float | None = None,
    task: str | None = None,
    source: str = "",
    decode_threads: bool = False,
    thumbnails: bool = False,
) -> EpisodeAnalysis:
    """Run the Q2 diagnostic on one episode, decoding each tactile view once.

    Args:
        reader: The episode.
        options: Protocol thresholds.
        gripper: Where the measured width lives and its scale to millimetres.
        tactile_streams: Reader names of the tactile views (two on the Flexiv rig).
        fps: Control rate in Hz; ``None`` reads ``fps`` from the episode metadata.
        task: Task text; ``None`` reads ``language_instruction`` from the metadata.
        source: Source label recorded with the result.
        decode_threads: Let the decoder use several threads (off: one core per episode, the
            right choice when episodes run in parallel).
        thumbnails: Keep a coarse pixel grid of every tactile frame in ``views`` (the audit).

    Raises:
        SourceError: A stream is missing or unreadable, or the control rate is unknown.
    """
    keep_freed_memory()  # per-frame buffers reused, not re-faulted from the kernel
    ffmpeg_quiet()  # a worker process: FFmpeg's lines off, never through PyAV's callback
    episode = reader.episode_id
    if fps is None or task is None:
        meta = reader.metadata()
        fps = fps if fps is not None else _metadata_fps(meta, episode)
        task = task if task is not None else str(meta.get("language_instruction", ""))
    width, numeric_times = _read_width(reader, gripper)
    numeric_frames = len(width)
    measured = measured_rate_hz(numeric_times)
    rate = choose_rate(float(fps), measured, options)
    # lag 1 is always reduced too (one norm per frame beside the decode): the audit reads it
    lags = (*options.lags, 1)
    views = [
        view_activity(
            _frames(reader, s, decode_threads),
            lag=options.lag,
            lags=lags,
            stream=s,
            episode=episode,
            thumbnails=thumbnails,
        )
        for s in tactile_streams
    ]
    by_lag = {
        k: combine_views(
            views,
            numeric_frames=numeric_frames,
            lag=k,
            drop_keyframes=options.drop_keyframes,
            episode=episode,
        )
        for k in options.lags
    }
    activity = by_lag.pop(options.lag)
    width = width[: activity.frames]
    seg = segment(width, fps=rate, options=options)
    return EpisodeAnalysis(
        episode=episode,
        source=source,
        task=task,
        fps=rate,
        schema_fps=float(fps),
        measured_fps=measured,
        other_lags=by_lag,
        views=tuple(views),
        numeric_times_ns=numeric_times,
        intra_only=activity.intra_only,
        options=options,
        c_t=activity.c_t,
        kept=activity.kept,
        dropped=activity.dropped,
        phase=seg.phase,
        width_mm=width,
        filtered_mm=seg.filtered_mm,
        holds=seg.holds,
        movements=seg.movements,
        keyframes=activity.keyframes,
        view_frames=activity.view_frames,
        numeric_frames=numeric_frames,
    )


def _read_width(reader: EpisodeReader, gripper: GripperSpec) -> tuple[np.ndarray, np.ndarray | None]:
    table = reader.read_table(gripper.key)
    width = read_width_mm_from(table, gripper, episode=reader.episode_id)
    return width, table.time_ns


def _frames(reader: EpisodeReader, stream: str, threads: bool) -> Iterator[Frame]:
    """Decode a view at its stored resolution (the activity is defined on those pixels)."""
    return reader.iter_frames(stream, threads=threads)


def _metadata_fps(meta: dict[str, object], episode: str) -> float:
    value = meta.get("fps")
    if isinstance(value, int | float) and value > 0:
        return float(value)
    raise SourceError(
        "control rate unknown: the episode metadata has no positive `fps`; pass fps= (the schema's `fps`)",
        episode=episode,
        stream="metadata",
    )
