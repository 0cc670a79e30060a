"""Align camera frames and table rows onto the control clock.

The control clock is the time column of one numeric stream (or a fixed-rate grid). Each
camera frame is matched to the nearest control tick within a tolerance (default half a
period); a tick left without a frame holds the previous one for at most ``max_hold`` ticks,
beyond which the episode fails with an error naming the stream and the time. Streams
without timestamps fall back to index alignment, with a warning when lengths differ.

Everything here is pure numpy on integer nanoseconds: no decoding, no files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tacdata.dataset.alignment_report import StreamReport
from tacdata.errors import AlignmentError

__all__ = ["StreamAlignment", "align_frames", "check_monotonic", "fixed_grid", "match_rows"]


@dataclass(frozen=True)
class StreamAlignment:
    """How one stream was mapped onto the control ticks.

    Attributes:
        stream: Stream name.
        source_index: ``(T,)`` int64: the source frame (or row) shown at each control tick.
        frames: Frames (rows) the stream has.
        matched: Ticks that got a frame within tolerance.
        held: Ticks filled by holding a neighbouring frame.
        dropped: Source frames no tick uses (duplicates for one tick, or outside the clock).
        max_offset_ms: Largest |frame time - tick time| over matched ticks, in milliseconds.
        max_hold_run: Longest run of consecutive held ticks.
        method: ``timestamps`` or ``index``.
        warnings: Human-readable notes (length mismatches under index alignment).
    """

    stream: str
    source_index: np.ndarray = field(repr=False)
    frames: int
    matched: int
    held: int
    dropped: int
    max_offset_ms: float
    max_hold_run: int
    method: str
    warnings: tuple[str, ...] = ()

    @property
    def one_to_one(self) -> bool:
        """Frame ``i`` is shown at tick ``i`` for every tick and every frame is used."""
        n = len(self.source_index)
        return self.frames == n and bool(np.array_equal(self.source_index, np.arange(n)))

    def report(self) -> StreamReport:
        """The alignment summary stored with the episode's provenance (no per-tick arrays)."""
        return StreamReport(
            stream=self.stream,
            frames=int(self.frames),
            matched=int(self.matched),
            held=int(self.held),
            dropped=int(self.dropped),
            max_offset_ms=round(float(self.max_offset_ms), 3),
            max_hold_run=int(self.max_hold_run),
            method=self.method,
            warnings=tuple(self.warnings),
        )


def fixed_grid(start_ns: int, end_ns: int, rate_hz: float) -> np.ndarray:
    """Tick times in ns of a fixed-rate grid covering ``[start_ns, end_ns]``."""
    period = 1e9 / rate_hz
    n = int(np.floor((end_ns - start_ns + 1_000) / period)) + 1  # 1 us slack for integer ticks
    return (start_ns + np.round(np.arange(n) * period)).astype(np.int64)


def check_monotonic(times_ns: np.ndarray, *, stream: str, episode: str | None = None) -> None:
    """Raise when timestamps go backwards (equal neighbours are allowed)."""
    if len(times_ns) < 2:
        return
    back = np.flatnonzero(np.diff(times_ns) < 0)
    if len(back):
        i = int(back[0]) + 1
        raise AlignmentError(
            f"timestamps go backwards at row {i + 1} ({times_ns[i - 1]} ns then {times_ns[i]} ns); "
            "fix the recording's clock or drop the bad rows",
            episode=episode,
            stream=stream,
            time_s=(int(times_ns[i]) - int(times_ns[0])) / 1e9,
        )


def align_frames(
    ticks_ns: np.ndarray | None,
    frame_ns: np.ndarray | None,
    *,
    n_ticks: int,
    n_frames: int,
    tolerance_ns: int,
    max_hold: int,
    stream: str,
    episode: str | None = None,
    index_fallback: bool = True,
    unit: str = "frame",
) -> StreamAlignment:
    """Map a camera stream's frames onto ``n_ticks`` control ticks.

    Args:
        ticks_ns: Tick times, or ``None`` when the clock has no timestamps.
        frame_ns: Frame capture times, or ``None`` when the stream has none.
        n_ticks: Number of control ticks.
        n_frames: Number of frames in the stream.
        tolerance_ns: Max |frame - tick| for a match.
        max_hold: Most consecutive ticks a gap may be filled by holding a frame.
        stream: Stream name (for reports and errors).
        episode: Episode id (for errors).
        index_fallback: Allow index alignment when timestamps are missing.
        unit: What the stream's items are called in errors (``frame``; ``row`` for a table).

    Raises:
        AlignmentError: No frames, timestamps going backwards, a gap longer than
            ``max_hold`` ticks, or missing timestamps when index fallback is off.
    """
    if n_frames == 0:
        raise AlignmentError("stream has no frames (zero-length video?)", episode=episode, stream=stream)
    if n_ticks == 0:
        raise AlignmentError("the control clock has no ticks (zero-length episode)", episode=episode)
    if ticks_ns is None or frame_ns is None:
        if not index_fallback:
            raise AlignmentError(
                "no timestamps to align by and index fallback is off (alignment.index_fallback)",
                episode=episode,
                stream=stream,
            )
        return _by_index(n_ticks, n_frames, max_hold, stream, episode)
    if len(frame_ns) != n_frames:
        raise AlignmentError(
            f"timestamps.csv has {len(frame_ns)} rows but the video has {n_frames} frames; "
            "they must describe the same frames",
            episode=episode,
            stream=stream,
        )
    check_monotonic(frame_ns, stream=stream, episode=episode)
    return _by_time(ticks_ns, frame_ns, tolerance_ns, max_hold, stream, episode, unit)


def _by_index(
    n_ticks: int, n_frames: int, max_hold: int, stream: str, episode: str | None
) -> StreamAlignment:
    warnings: tuple[str, ...] = ()
    held = max(0, n_ticks - n_frames)
    if n_frames != n_ticks:
        fix = f"last frame held {held} ticks" if held else f"{n_frames - n_ticks} frames dropped"
        warnings = (
            f"no timestamps: aligned by index, but the stream has {n_frames} frames "
            f"for {n_ticks} ticks ({fix})",
        )
    if held > max_hold:
        raise AlignmentError(
            f"no timestamps and the stream is {held} frames shorter than the clock ({n_frames} vs "
            f"{n_ticks}); padding exceeds alignment.max_hold={max_hold}",
            episode=episode,
            stream=stream,
            time_s=None,
        )
    index = np.minimum(np.arange(n_ticks), n_frames - 1).astype(np.int64)
    return StreamAlignment(
        stream=stream,
        source_index=index,
        frames=n_frames,
        matched=min(n_ticks, n_frames),
        held=held,
        dropped=max(0, n_frames - n_ticks),
        max_offset_ms=0.0,
        max_hold_run=held,
        method="index",
        warnings=warnings,
    )


def _by_time(
    ticks: np.ndarray,
    frames: np.ndarray,
    tol: int,
    max_hold: int,
    stream: str,
    episode: str | None,
    unit: str,
) -> StreamAlignment:
    n_ticks = len(ticks)
    # nearest tick of each frame
    pos = np.searchsorted(ticks, frames)
    left = np.clip(pos - 1, 0, n_ticks - 1)
    right = np.clip(pos, 0, n_ticks - 1)
    nearest = np.where(np.abs(frames - ticks[left]) <= np.abs(ticks[right] - frames), left, right)
    offset = np.abs(frames - ticks[nearest])
    ok = offset <= tol
    # per tick keep the closest frame among those that chose it
    best = np.full(n_ticks, -1, dtype=np.int64)
    best_off = np.full(n_ticks, np.iinfo(np.int64).max, dtype=np.int64)
    for j in np.flatnonzero(ok):
        t = nearest[j]
        if offset[j] < best_off[t]:
            best[t], best_off[t] = j, offset[j]
    matched_ticks = best >= 0
    if not matched_ticks.any():
        raise AlignmentError(
            f"no {unit} lies within {tol / 1e6:.1f} ms of any control tick ({unit}s span "
            f"{(frames[0] - ticks[0]) / 1e9:.3f}..{(frames[-1] - ticks[0]) / 1e9:.3f} s of the clock); "
            "the stream's clock is offset or in another unit (a driver stamping headers with its own "
            "clock: `tacdata inspect` shows each topic's header-minus-log offset, and the source option "
            "`time_sources: {TOPIC: log}` aligns that topic by log time)",
            episode=episode,
            stream=stream,
            time_s=0.0,
        )
    index, worst, worst_at = _fill(best, matched_ticks)
    if worst > max_hold:
        raise AlignmentError(
            f"{worst} consecutive control ticks have no {unit} within {tol / 1e6:.1f} ms (more than "
            f"alignment.max_hold={max_hold}); the stream dropped {unit}s or its timestamps exceed tolerance",
            episode=episode,
            stream=stream,
            time_s=(int(ticks[worst_at]) - int(ticks[0])) / 1e9,
        )
    used = np.zeros(len(frames), dtype=bool)
    used[index] = True
    return StreamAlignment(
        stream=stream,
        source_index=index,
        frames=len(frames),
        matched=int(matched_ticks.sum()),
        held=int((~matched_ticks).sum()),
        dropped=int((~used).sum()),
        max_offset_ms=float(best_off[matched_ticks].max()) / 1e6,
        max_hold_run=worst,
        method="timestamps",
    )


def _fill(best: np.ndarray, matched: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Hold the previous matched frame over gaps (leading gaps take the first match).

    Returns the filled index, the longest run of held ticks and the tick where it starts.
    """
    n = len(best)
    idx = np.where(matched, np.arange(n), -1)
    last = np.maximum.accumulate(idx)
    first = int(np.flatnonzero(matched)[0])
    filled = np.where(last >= 0, best[np.maximum(last, 0)], best[first])
    # monotone source index (a later tick may match an earlier frame only by jitter)
    filled = np.maximum.accumulate(filled)
    longest, start, run_len, run_start = 0, 0, 0, 0
    for i in range(n):
        if matched[i]:
            run_len = 0
            continue
        if run_len == 0:
            run_start = i
        run_len += 1
        if run_len > longest:
            longest, start = run_len, run_start
    return filled.astype(np.int64), longest, start


def match_rows(
    ticks_ns: np.ndarray,
    rows_ns: np.ndarray,
    *,
    tolerance_ns: int,
    stream: str,
    episode: str | None = None,
) -> np.ndarray:
    """Row of a table nearest each tick; every tick must have a row within tolerance.

    Raises:
        AlignmentError: Naming the first tick whose nearest row is too far away.
    """
    check_monotonic(rows_ns, stream=stream, episode=episode)
    pos = np.clip(np.searchsorted(rows_ns, ticks_ns), 0, len(rows_ns) - 1)
    prev = np.clip(pos - 1, 0, len(rows_ns) - 1)
    pick = np.where(np.abs(rows_ns[prev] - ticks_ns) <= np.abs(rows_ns[pos] - ticks_ns), prev, pos)
    off = np.abs(rows_ns[pick] - ticks_ns)
    bad = np.flatnonzero(off > tolerance_ns)
    if len(bad):
        i = int(bad[0])
        raise AlignmentError(
            f"no row within {tolerance_ns / 1e6:.1f} ms of control tick {i} (nearest is "
            f"{off[i] / 1e6:.1f} ms away); the table's timestamps exceed tolerance",
            episode=episode,
            stream=stream,
            time_s=(int(ticks_ns[i]) - int(ticks_ns[0])) / 1e9,
        )
    return pick.astype(np.int64)
