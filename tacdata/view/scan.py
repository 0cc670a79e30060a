"""Demux a video (or one episode's segment of a shared file) without decoding a pixel.

What the scan finds decides how the video reaches rerun (:func:`tacdata.view.video.choose_method`);
its packet selection is what the loggers copy: Annex B samples, or an in-memory MP4.
"""

from __future__ import annotations

import io
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from tacdata.errors import DecodeError

__all__ = ["Segment", "VideoScan", "iter_annexb", "remux_segment", "scan_video"]

_ANNEXB_FILTERS = {"h264": "h264_mp4toannexb", "hevc": "hevc_mp4toannexb"}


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


def remux_segment(scan: VideoScan, *, episode: str | None, stream: str | None) -> bytes:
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
