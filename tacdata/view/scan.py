"""Which packets of a video (or of one episode's segment of a shared file) the viewer logs.

The packets come from the file's :class:`~tacdata.video.index.VideoIndex` (one demux, no
pixel decoded), the segment's frames from :class:`~tacdata.video.segment.VideoSegment`'s rule.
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
from tacdata.video.errors import FFMPEG_ERRORS, decode_error
from tacdata.video.index import VideoIndex
from tacdata.video.segment import VideoSegment

__all__ = ["VideoScan", "iter_annexb", "remux_segment", "scan_video"]

_ANNEXB_FILTERS = {"h264": "h264_mp4toannexb", "hevc": "hevc_mp4toannexb"}


@dataclass(frozen=True)
class VideoScan:
    """The frames of a video (or of one segment) to log, as its index selects them.

    Attributes:
        index: The file's index (of the segment's GOPs only, for a segment).
        pts: ``(N,)`` int64 pts of the selected frames, in decode order.
        keyframe_first: Whether the first selected packet in decode order is a keyframe.
        reordered: Whether pts go backwards in decode order (B-frames).
        seek_pts: pts of the keyframe the selected range decodes from.
    """

    index: VideoIndex
    pts: np.ndarray
    keyframe_first: bool
    reordered: bool
    seek_pts: int

    @property
    def path(self) -> Path:
        """The video file."""
        return self.index.path

    @property
    def codec(self) -> str:
        """FFmpeg codec name (``h264``, ``hevc``, ``av1``, ...)."""
        return self.index.codec

    @property
    def mp4(self) -> bool:
        """Whether the container is MP4/MOV (what ``rr.AssetVideo`` reads)."""
        return self.index.mp4

    @property
    def time_base(self) -> Fraction:
        """Stream time base (seconds per pts tick)."""
        return self.index.time_base

    @property
    def frames(self) -> int:
        """Number of selected frames."""
        return len(self.pts)

    def presentation_pts(self) -> np.ndarray:
        """Selected pts in presentation order."""
        return np.sort(self.pts)


def scan_video(
    path: Path,
    *,
    segment: VideoSegment | None = None,
    episode: str | None = None,
    stream: str | None = None,
) -> VideoScan:
    """Select the frames of ``path`` (or of one episode's ``segment`` of it) without decoding a pixel.

    Raises:
        DecodeError: The file cannot be demuxed, or the segment holds fewer frames than its span
            (``meta/episodes`` timestamps that do not match the video).
    """
    index = VideoIndex.read(path, segment=segment, episode=episode, stream=stream)
    keep = np.ones(index.frames, dtype=bool) if segment is None else index.within(*segment.window)
    picked = np.flatnonzero(keep)
    if segment is not None and (len(picked) < segment.frames or not len(picked)):
        raise DecodeError(
            f"the video holds {len(picked)} frames in [{segment.start_s:.3f}, {segment.stop_s:.3f}) s "
            f"but the episode has {segment.frames}; the dataset's meta/episodes timestamps do not "
            "match its videos",
            episode=episode,
            stream=stream if stream is not None else segment.key,
            file=path,
            time_s=segment.start_s,
        )
    pts = index.packet_pts[keep]
    if not len(picked):  # an empty file
        return VideoScan(index, pts, keyframe_first=False, reordered=False, seek_pts=0)
    keys = index.keyframe_pts[index.keyframe_pts <= pts.min()]
    return VideoScan(
        index,
        pts,
        keyframe_first=bool(index.packet_keyframe[picked[0]]),
        reordered=bool(len(pts) > 1 and np.any(np.diff(pts) <= 0)),
        seek_pts=int(keys.max()) if len(keys) else int(index.packet_pts.min()),
    )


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
    except FFMPEG_ERRORS as exc:
        raise decode_error(
            exc,
            "cannot read video packets",
            hint="the file is corrupt or truncated",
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
    except FFMPEG_ERRORS as exc:
        raise decode_error(
            exc,
            "cannot copy the episode's video packets",
            hint="the file is corrupt or truncated",
            episode=episode,
            stream=stream,
            file=scan.path,
        ) from exc
    return buf.getvalue()
