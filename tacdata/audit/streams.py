"""Stream timing from recorded timestamps (rate, dropped-frame bursts, jitter) and the
bitrate of a tactile view's encoded stream."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tacdata.errors import DecodeError
from tacdata.sources.base import EpisodeReader
from tacdata.video.index import VideoIndex

__all__ = ["StreamTiming", "stream_bitrate_kbps", "stream_timing"]

#: Containers whose packets tacdata can sum for a bitrate (message sources have none).
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi", ".webm")


@dataclass(frozen=True)
class StreamTiming:
    """What a stream's recorded timestamps say.

    Attributes:
        frames: Recorded frames (rows).
        rate_hz: ``1 / median(period)``; ``None`` without timestamps.
        dropped_frames: Frames missing from the gaps (a period of ``m`` median periods misses
            ``m - 1`` frames).
        longest_gap_frames: Most frames missing in one gap.
        jitter_ms: Standard deviation of the periods that miss no frame, in milliseconds.
    """

    frames: int
    rate_hz: float | None = None
    dropped_frames: int = 0
    longest_gap_frames: int = 0
    jitter_ms: float | None = None

    @property
    def period_ms(self) -> float | None:
        """Median period in milliseconds."""
        return None if not self.rate_hz else 1000.0 / self.rate_hz


def stream_timing(times_ns: np.ndarray | None, frames: int) -> StreamTiming:
    """Rate, gaps and jitter of a stream from its recorded times (frame count only without)."""
    if times_ns is None or len(times_ns) < 3:
        return StreamTiming(frames=frames)
    periods = np.diff(np.asarray(times_ns, dtype=np.int64)).astype(np.float64)
    positive = periods[periods > 0]
    if len(positive) == 0:
        return StreamTiming(frames=frames)
    median = float(np.median(positive))
    steps = np.maximum(np.rint(periods / median), 1.0)
    missing = steps - 1
    regular = periods[steps == 1]
    jitter = float(regular.std() / 1e6) if len(regular) > 1 else None
    return StreamTiming(
        frames=frames,
        rate_hz=1e9 / median,
        dropped_frames=int(missing.sum()),
        longest_gap_frames=int(missing.max()) if len(missing) else 0,
        jitter_ms=jitter,
    )


def stream_bitrate_kbps(reader: EpisodeReader, stream: str, duration_s: float) -> float | None:
    """Average bitrate of a view's encoded stream over the episode (kbit/s).

    A per-episode video file (the folder layout) counts the whole file (a container adds well
    under 1% at these rates); an episode's span of a shared LeRobot MP4 counts the packets
    inside its span. Message sources (MCAP, bags) give ``None``: their frames are not one
    encoded stream.
    """
    info = next((s for s in reader.streams() if s.name == stream), None)
    if info is None or duration_s <= 0 or Path(info.path).suffix.lower() not in VIDEO_SUFFIXES:
        return None
    locate = getattr(reader, "video_segment", None)  # DatasetEpisode: a span of a shared file
    span = locate(stream) if callable(locate) else None
    if span is None:
        try:
            return Path(info.path).stat().st_size * 8 / duration_s / 1000.0
        except OSError:
            return None
    try:
        index = VideoIndex.read(Path(info.path), segment=span)
    except DecodeError:
        return None  # no bitrate of an unreadable video: the decode checks name what is wrong
    return index.bytes_within(*span.window) * 8 / duration_s / 1000.0
