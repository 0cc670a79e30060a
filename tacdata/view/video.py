"""Log a video to rerun as the viewer's own video, never as a pile of decoded frames.

Where the stored stream is H.264 or H.265 without B-frames its packets go to
``rr.VideoStream`` as Annex B samples, one per frame, untouched (PyAV's
``h264_mp4toannexb``/``hevc_mp4toannexb`` bitstream filters only re-frame them). Other MP4
streams (AV1, VP9, B-frames) go to ``rr.AssetVideo`` with one ``rr.VideoFrameReference`` per
frame. Anything else is decoded frame by frame and logged as JPEG images, the last resort.
"""

from __future__ import annotations

import enum
import io
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import rerun as rr

from tacdata.errors import DecodeError
from tacdata.view.timeline import FRAME_INDEX, TIMESTAMP, SampleTimes

__all__ = [
    "Segment",
    "VideoLog",
    "VideoMethod",
    "VideoScan",
    "choose_method",
    "iter_annexb",
    "log_images",
    "log_packets",
    "log_video",
    "scan_video",
]

#: Codecs rerun's VideoStream decodes (samples in Annex B).
STREAM_CODECS: dict[str, rr.VideoCodec] = {"h264": rr.VideoCodec.H264, "hevc": rr.VideoCodec.H265}
#: Codecs rerun's AssetVideo decodes from an MP4 container.
ASSET_CODECS = frozenset({"h264", "hevc", "av1", "vp9"})
_ANNEXB_FILTERS = {"h264": "h264_mp4toannexb", "hevc": "hevc_mp4toannexb"}
#: Packets per ``send_columns`` call: bounds memory whatever the episode length.
CHUNK = 256
JPEG_QUALITY = 90


class VideoMethod(enum.StrEnum):
    """How a video reaches the viewer."""

    STREAM = "stream"  # rr.VideoStream: the stored packets, Annex B, no re-encode
    ASSET = "asset"  # rr.AssetVideo (MP4 bytes) + rr.VideoFrameReference per frame
    IMAGE = "image"  # decoded frames as JPEG images (last resort)


@dataclass(frozen=True)
class Segment:
    """One episode's frames inside a video file that holds several (LeRobot v3.0).

    Attributes:
        start_s: Presentation time of the episode's first frame in the file, in seconds.
        frames: Number of frames of the episode.
    """

    start_s: float
    frames: int


@dataclass(frozen=True)
class VideoScan:
    """What demuxing (not decoding) a video tells about the frames to log.

    Attributes:
        path: The video file.
        codec: FFmpeg codec name (``h264``, ``hevc``, ``av1``, ...).
        mp4: Whether the container is MP4/MOV (what ``rr.AssetVideo`` reads).
        width: Frame width in pixels.
        height: Frame height in pixels.
        time_base: Stream time base (seconds per pts tick).
        pts: ``(N,)`` int64 pts of the selected frames, in decode order.
        keyframe_first: Whether the first selected packet in decode order is a keyframe.
        reordered: Whether pts go backwards in decode order (B-frames).
        seek_pts: pts of the keyframe the selected range decodes from.
    """

    path: Path
    codec: str
    mp4: bool
    width: int
    height: int
    time_base: Fraction
    pts: np.ndarray
    keyframe_first: bool
    reordered: bool
    seek_pts: int

    @property
    def frames(self) -> int:
        """Number of selected frames."""
        return len(self.pts)

    def presentation_pts(self) -> np.ndarray:
        """Selected pts in presentation order."""
        return np.sort(self.pts)


@dataclass(frozen=True)
class VideoLog:
    """What was logged for one video entity.

    Attributes:
        entity: Entity path.
        method: How the frames were logged.
        codec: Codec of the stored stream.
        samples: Frames logged (video samples, frame references or images).
        frames_in_file: Frames the video (or its segment) holds.
    """

    entity: str
    method: VideoMethod
    codec: str
    samples: int
    frames_in_file: int


def scan_video(
    path: Path, *, segment: Segment | None = None, episode: str | None = None, stream: str | None = None
) -> VideoScan:
    """Demux ``path`` (or one episode's segment of it) without decoding a pixel."""
    try:
        with av.open(str(path)) as container:
            vs = container.streams.video[0]
            tb = vs.time_base or Fraction(1, 90000)
            if segment is not None:
                _seek(container, vs, segment.start_s)
            rows = _demux_rows(container, vs, segment, tb)
            codec = vs.codec_context.codec.canonical_name  # "av1", not the decoder "libdav1d"
            width, height = vs.codec_context.width, vs.codec_context.height
            mp4 = "mp4" in (container.format.name or "")
    except (av.error.FFmpegError, IndexError, OSError) as exc:
        raise DecodeError(
            f"cannot demux video ({exc}); the file is missing, truncated or not a video",
            episode=episode,
            stream=stream,
            file=path,
        ) from exc
    pts = np.array([r[0] for r in rows], dtype=np.int64)
    keys = [r[1] for r in rows]
    if segment is not None:
        chosen = _segment_pts(pts, segment, tb, episode=episode, stream=stream, path=path)
        keep = np.isin(pts, chosen)
        seek_candidates = [p for p, k in rows if k and p <= chosen.min()]
        seek_pts = max(seek_candidates) if seek_candidates else int(pts.min())
        first = int(np.flatnonzero(keep)[0])
        keyframe_first = keys[first]
        pts = pts[keep]
    else:
        seek_pts = int(pts[0]) if len(pts) else 0
        keyframe_first = bool(keys and keys[0])
    reordered = bool(len(pts) > 1 and np.any(np.diff(pts) <= 0))
    return VideoScan(
        path=Path(path),
        codec=codec,
        mp4=mp4,
        width=width,
        height=height,
        time_base=tb,
        pts=pts,
        keyframe_first=keyframe_first,
        reordered=reordered,
        seek_pts=seek_pts,
    )


def _seek(container: av.container.InputContainer, vs: av.video.stream.VideoStream, start_s: float) -> None:
    """Seek to the keyframe at or before ``start_s`` (a little earlier, for rounding)."""
    tb = vs.time_base or Fraction(1, 90000)
    target = int((start_s - 0.5) / tb) if start_s > 0.5 else 0
    if target > 0:
        container.seek(target, stream=vs, backward=True, any_frame=False)


def _demux_rows(
    container: av.container.InputContainer,
    vs: av.video.stream.VideoStream,
    segment: Segment | None,
    tb: Fraction,
) -> list[tuple[int, bool]]:
    """``(pts, keyframe)`` of each packet in decode order (up to the segment's end)."""
    rows: list[tuple[int, bool]] = []
    start_pts = -np.inf if segment is None else (segment.start_s - _tolerance_s(vs)) / tb
    inside = 0
    for packet in container.demux(vs):
        if packet.size == 0:
            continue
        pts = packet.pts if packet.pts is not None else packet.dts
        if pts is None:
            pts = rows[-1][0] + 1 if rows else 0
        if segment is not None and inside >= segment.frames and packet.is_keyframe:
            break  # the next GOP starts: every frame of the segment has been seen
        rows.append((int(pts), bool(packet.is_keyframe)))
        if pts >= start_pts:
            inside += 1
    return rows


def _tolerance_s(vs: av.video.stream.VideoStream) -> float:
    rate = vs.average_rate or vs.guessed_rate or 30
    return 0.5 / float(rate)


def _segment_pts(
    pts: np.ndarray, segment: Segment, tb: Fraction, *, episode: str | None, stream: str | None, path: Path
) -> np.ndarray:
    """The ``segment.frames`` smallest pts at or after the segment start."""
    # half a frame of slack either side of the nominal start (timestamps are i / fps)
    seconds = pts.astype(np.float64) * float(tb)
    order = np.sort(pts[seconds >= segment.start_s - 0.5 / _fps_of(pts, tb)])
    if len(order) < segment.frames:
        raise DecodeError(
            f"the video holds {len(order)} frames from t={segment.start_s:.3f}s but the episode has "
            f"{segment.frames}; the dataset's meta/episodes timestamps do not match its videos",
            episode=episode,
            stream=stream,
            file=path,
            time_s=segment.start_s,
        )
    return order[: segment.frames]


def _fps_of(pts: np.ndarray, tb: Fraction) -> float:
    if len(pts) < 2:
        return 30.0
    step = float(np.median(np.diff(np.sort(pts)))) * float(tb)
    return 1.0 / step if step > 0 else 30.0


def choose_method(scan: VideoScan, prefer: VideoMethod | None = None) -> VideoMethod:
    """Packets where rerun can play them, else the MP4 asset, else decoded images."""
    stream_ok = scan.codec in STREAM_CODECS and not scan.reordered and scan.keyframe_first
    asset_ok = scan.codec in ASSET_CODECS and scan.mp4
    if prefer is VideoMethod.IMAGE:
        return VideoMethod.IMAGE
    if stream_ok and prefer in (None, VideoMethod.STREAM):
        return VideoMethod.STREAM
    if asset_ok:
        return VideoMethod.ASSET
    return VideoMethod.STREAM if stream_ok else VideoMethod.IMAGE


def iter_annexb(scan: VideoScan, *, episode: str | None = None, stream: str | None = None) -> Iterator[bytes]:
    """Yield the selected packets of an H.264/H.265 video as Annex B samples, in decode order."""
    wanted = set(scan.pts.tolist())
    remaining = len(wanted)
    try:
        with av.open(str(scan.path)) as container:
            vs = container.streams.video[0]
            bsf = av.bitstream.BitStreamFilterContext(_ANNEXB_FILTERS[scan.codec], vs)
            if scan.seek_pts > 0:
                container.seek(scan.seek_pts, stream=vs, backward=True, any_frame=False)
            for packet in container.demux(vs):
                if remaining == 0:
                    break
                pts = packet.pts if packet.pts is not None else packet.dts
                if packet.size == 0 or pts not in wanted:
                    continue
                remaining -= 1
                for out in bsf.filter(packet):
                    yield bytes(out)
            for out in bsf.filter(None):
                yield bytes(out)
    except (av.error.FFmpegError, OSError) as exc:
        raise DecodeError(
            f"cannot read video packets ({exc}); the file is corrupt or truncated",
            episode=episode,
            stream=stream,
            file=scan.path,
        ) from exc


def log_video(
    rec: rr.RecordingStream,
    entity: str,
    path: Path,
    times: SampleTimes,
    *,
    segment: Segment | None = None,
    prefer: VideoMethod | None = None,
    episode: str | None = None,
    stream: str | None = None,
) -> VideoLog:
    """Log one video (or one episode's segment of a shared file) on ``entity``.

    Frame ``k`` in presentation order goes to ``times[k]``; when the video and ``times``
    disagree in length only the common prefix is logged (``VideoLog`` reports both).
    """
    scan = scan_video(path, segment=segment, episode=episode, stream=stream)
    method = choose_method(scan, prefer)
    n = min(scan.frames, len(times))
    times = times.head(n)
    if method is VideoMethod.STREAM:
        _log_stream(rec, entity, scan, times, episode=episode, stream=stream)
    elif method is VideoMethod.ASSET:
        _log_asset(rec, entity, scan, times, whole=segment is None, episode=episode, stream=stream)
    else:
        images = _decoded_images(scan, episode=episode, stream=stream)
        n = log_images(rec, entity, images, times)
    return VideoLog(entity=entity, method=method, codec=scan.codec, samples=n, frames_in_file=scan.frames)


def _log_stream(
    rec: rr.RecordingStream,
    entity: str,
    scan: VideoScan,
    times: SampleTimes,
    *,
    episode: str | None,
    stream: str | None,
) -> None:
    log_packets(rec, entity, scan.codec, iter_annexb(scan, episode=episode, stream=stream), times)


def log_packets(
    rec: rr.RecordingStream, entity: str, codec: str, samples: Iterable[bytes], times: SampleTimes
) -> int:
    """Log Annex B H.264/H.265 samples (one per frame, e.g. from MCAP messages) as a VideoStream."""
    rec.log(entity, rr.VideoStream(codec=STREAM_CODECS[codec]), static=True)
    chunk: list[bytes] = []
    start = 0
    for sample in samples:
        if start + len(chunk) >= len(times):
            break
        chunk.append(sample)
        if len(chunk) == CHUNK:
            _send_samples(rec, entity, chunk, times, start)
            start += len(chunk)
            chunk = []
    if chunk:
        _send_samples(rec, entity, chunk, times, start)
    return start + len(chunk)


def _send_samples(
    rec: rr.RecordingStream, entity: str, chunk: list[bytes], times: SampleTimes, start: int
) -> None:
    rec.send_columns(
        entity,
        indexes=times.columns(start, start + len(chunk)),
        columns=rr.VideoStream.columns(sample=chunk),
    )


def _log_asset(
    rec: rr.RecordingStream,
    entity: str,
    scan: VideoScan,
    times: SampleTimes,
    *,
    whole: bool,
    episode: str | None,
    stream: str | None,
) -> None:
    if whole:
        asset = rr.AssetVideo(path=scan.path)
        base = 0
    else:
        asset = rr.AssetVideo(contents=_remux(scan, episode=episode, stream=stream), media_type="video/mp4")
        base = scan.seek_pts
    rec.log(entity, asset, static=True)
    pts = scan.presentation_pts()[: len(times)]
    ref_ns = np.round((pts - base).astype(np.float64) * float(scan.time_base) * 1e9).astype(np.int64)
    if whole:
        # rerun's own reading of the container (edit lists, start offsets) is the reference
        own = asset.read_frame_timestamps_nanos()
        if len(own) >= len(ref_ns):
            ref_ns = np.asarray(own[: len(ref_ns)], dtype=np.int64)
    rec.send_columns(
        entity,
        indexes=times.columns(),
        columns=rr.VideoFrameReference.columns_nanos(ref_ns),
    )


def _remux(scan: VideoScan, *, episode: str | None, stream: str | None) -> bytes:
    """Copy the packets of the selected range (from its keyframe) into an in-memory MP4."""
    last = int(scan.pts.max())
    buf = io.BytesIO()
    try:
        with av.open(str(scan.path)) as src, av.open(buf, mode="w", format="mp4") as dst:
            vs = src.streams.video[0]
            out = dst.add_stream_from_template(vs, opaque=True)
            if scan.seek_pts > 0:
                src.seek(scan.seek_pts, stream=vs, backward=True, any_frame=False)
            for packet in src.demux(vs):
                if packet.size == 0 or packet.pts is None or packet.dts is None:
                    continue
                if packet.dts > last and packet.is_keyframe:
                    break
                if packet.pts < scan.seek_pts and packet.dts < scan.seek_pts:
                    continue
                packet.pts -= scan.seek_pts
                packet.dts -= scan.seek_pts
                packet.stream = out
                dst.mux(packet)
    except (av.error.FFmpegError, OSError) as exc:
        raise DecodeError(
            f"cannot copy the episode's video packets ({exc})", episode=episode, stream=stream, file=scan.path
        ) from exc
    return buf.getvalue()


def _decoded_images(scan: VideoScan, *, episode: str | None, stream: str | None) -> Iterator[np.ndarray]:
    """Decode the selected frames one at a time, in presentation order."""
    wanted = set(scan.pts.tolist())
    try:
        with av.open(str(scan.path)) as container:
            vs = container.streams.video[0]
            vs.thread_type = "AUTO"
            if scan.seek_pts > 0:
                container.seek(scan.seek_pts, stream=vs, backward=True, any_frame=False)
            for frame in container.decode(vs):
                if frame.pts in wanted:
                    wanted.discard(frame.pts)
                    yield frame.to_ndarray(format="rgb24")
                    if not wanted:
                        return
    except (av.error.FFmpegError, OSError) as exc:
        raise DecodeError(
            f"video decode failed ({exc}); the file is corrupt or truncated",
            episode=episode,
            stream=stream,
            file=scan.path,
        ) from exc


def log_images(
    rec: rr.RecordingStream,
    entity: str,
    images: Iterable[np.ndarray],
    times: SampleTimes,
    *,
    jpeg_quality: int | None = JPEG_QUALITY,
) -> int:
    """Log ``(H, W, 3)`` uint8 RGB frames one at a time (JPEG unless ``jpeg_quality`` is None)."""
    n = 0
    for image, index, ns in zip(images, times.frame_index, times.time_ns, strict=False):
        rec.set_time(FRAME_INDEX, sequence=int(index))
        rec.set_time(TIMESTAMP, duration=np.timedelta64(int(ns), "ns"))
        archetype = rr.Image(image)
        rec.log(entity, archetype.compress(jpeg_quality) if jpeg_quality is not None else archetype)
        n += 1
    rec.reset_time()
    return n
