"""Decode video files frame by frame, never holding more than one frame."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from tacdata.video.errors import FFMPEG_ERRORS, decode_error
from tacdata.video.ffmpeg_log import no_python_log_callback
from tacdata.video.index import VideoIndex
from tacdata.video.scale import ScaleTo, frame_to_array
from tacdata.video.segment import VideoSegment

__all__ = [
    "DecodedFrame",
    "VideoProbe",
    "count_frames",
    "iter_decoded",
    "iter_segment",
    "probe",
    "set_threads",
]


@dataclass(frozen=True)
class DecodedFrame:
    """A decoded frame: index in presentation order, RGB pixels and the codec keyframe flag."""

    index: int
    image: np.ndarray
    keyframe: bool
    pts_s: float | None


@dataclass(frozen=True)
class VideoProbe:
    """Container-level facts about a video file (no decoding)."""

    codec: str
    width: int
    height: int
    frames: int | None
    fps: float | None
    pix_fmt: str | None


def probe(path: Path, *, stream: str | None = None, episode: str | None = None) -> VideoProbe:
    """Read codec, size, frame count and rate from the container header."""
    try:
        with closing(av.open(str(path))) as container:
            vs = container.streams.video[0]
            ctx = vs.codec_context
            fps = float(vs.average_rate) if vs.average_rate else None
            return VideoProbe(
                codec=ctx.codec.canonical_name,
                width=ctx.width,
                height=ctx.height,
                frames=vs.frames or None,
                fps=fps,
                pix_fmt=ctx.pix_fmt,
            )
    except FFMPEG_ERRORS as exc:
        raise decode_error(
            exc,
            "cannot open video",
            hint="the file is missing, truncated or not a video",
            episode=episode,
            stream=stream,
            file=path,
        ) from exc


def set_threads(codec_context: av.CodecContext, threads: bool) -> None:
    """Let a decoder use FFmpeg's frame threads, or keep it on exactly one thread.

    ``threads=False`` means one thread, not FFmpeg's default: that default is slice threading
    with one thread per core, whose per-row hand-offs (HEVC wavefronts) cost about a fifth
    more CPU than decoding on one thread, and which oversubscribes the cores when episodes
    already decode in parallel processes. Frame threads must not log through PyAV's Python
    callback (it deadlocks freeing the decoder, :mod:`tacdata.video.ffmpeg_log`), so turning
    them on routes FFmpeg's logs to its C callback first.
    """
    if threads:
        no_python_log_callback()
        codec_context.thread_type = "AUTO"
    else:
        codec_context.thread_count = 1


def iter_decoded(
    path: Path,
    *,
    stream: str | None = None,
    episode: str | None = None,
    fmt: str = "rgb24",
    threads: bool = True,
    size: ScaleTo | None = None,
) -> Iterator[DecodedFrame]:
    """Yield every frame of the first video stream of ``path`` in presentation order.

    ``size`` (``(width, height)``) scales each frame while it is converted (FFmpeg's scaler,
    area averaging when shrinking); ``None`` keeps the stored resolution.

    Keyframes are read from the decoded frames' own flags (``frame.key_frame``), never
    inferred from a nominal GOP: encoders insert scene-cut keyframes.

    Raises:
        DecodeError: The file cannot be opened, or a packet fails to decode (corrupt or
            truncated data). The error names the frame index reached.
    """
    return _decode(path, None, stream=stream, episode=episode, fmt=fmt, threads=threads, size=size)


def iter_segment(
    segment: VideoSegment,
    *,
    stream: str | None = None,
    episode: str | None = None,
    fmt: str = "rgb24",
    threads: bool = True,
    size: ScaleTo | None = None,
) -> Iterator[DecodedFrame]:
    """Yield the frames of one episode's segment of a shared video file, in presentation order.

    Seeks to the keyframe before the segment (decoding from the file's start would cost the
    earlier episodes' frames), drops the frames before :attr:`VideoSegment.window` and stops at
    its end. ``index`` counts from the segment's first frame and ``pts_s`` is relative to
    ``segment.start_s``; it is never ``None`` (a frame without pts is placed at ``index / fps``).
    ``stream`` defaults to the segment's feature key. Otherwise as :func:`iter_decoded`.

    Raises:
        DecodeError: As :func:`iter_decoded`.
    """
    return _decode(
        segment.path,
        segment,
        stream=segment.key if stream is None else stream,
        episode=episode,
        fmt=fmt,
        threads=threads,
        size=size,
    )


def _decode(
    path: Path,
    segment: VideoSegment | None,
    *,
    stream: str | None,
    episode: str | None,
    fmt: str,
    threads: bool,
    size: ScaleTo | None,
) -> Iterator[DecodedFrame]:
    """The one decode loop: the whole file, or only ``segment`` (times relative to its start)."""
    index = 0
    try:
        with av.open(str(path)) as container:
            vs = container.streams.video[0]
            set_threads(vs.codec_context, threads)
            tb = vs.time_base
            start, lo, hi = 0.0, -math.inf, math.inf
            if segment is not None:
                start, (lo, hi) = segment.start_s, segment.window
                if start > segment.half and tb is not None:
                    container.seek(int(start / tb), stream=vs, backward=True, any_frame=False)
            for frame in container.decode(vs):
                t = float(frame.pts * tb) if frame.pts is not None and tb else None
                if segment is not None:
                    if t is None:
                        t = start + index / segment.fps
                    if t < lo:
                        continue
                    if t >= hi:
                        break
                yield DecodedFrame(
                    index=index,
                    image=frame_to_array(frame, fmt=fmt, size=size),
                    keyframe=bool(frame.key_frame),
                    pts_s=None if t is None else t - start,
                )
                index += 1
    except GeneratorExit:
        # Closed early (or at interpreter exit, when av.error may be gone): nothing to report.
        raise
    except FFMPEG_ERRORS as exc:
        raise decode_error(
            exc, f"video decode failed after {index} frames", episode=episode, stream=stream, file=path
        ) from exc


def count_frames(path: Path, *, stream: str | None = None, episode: str | None = None) -> int:
    """Count frames by demuxing packets (exact, without decoding pixels): the file's :class:`VideoIndex`."""
    return VideoIndex.read(path, episode=episode, stream=stream).frames
