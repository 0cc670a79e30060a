"""Log a video to rerun as the viewer's own video, never as a pile of decoded frames.

Where the stored stream is H.264 or H.265 without B-frames its packets go to
``rr.VideoStream`` as Annex B samples, one per frame, untouched (PyAV's
``h264_mp4toannexb``/``hevc_mp4toannexb`` bitstream filters only re-frame them). Other MP4
streams (AV1, VP9, B-frames) go to ``rr.AssetVideo`` with one ``rr.VideoFrameReference`` per
frame. Anything else is decoded frame by frame and logged as JPEG images, the last resort.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np
import rerun as rr

from tacdata.modes import VideoMethod
from tacdata.video.decode import set_threads
from tacdata.video.errors import FFMPEG_ERRORS, decode_error
from tacdata.video.segment import VideoSegment
from tacdata.view.scan import VideoScan, iter_annexb, remux_segment, scan_video
from tacdata.view.timeline import FRAME_INDEX, TIMESTAMP, SampleTimes

__all__ = [
    "VideoLog",
    "VideoMethod",
    "VideoScan",
    "choose_method",
    "log_images",
    "log_packets",
    "log_video",
    "scan_video",
]

#: Codecs rerun's VideoStream decodes (samples in Annex B).
STREAM_CODECS: dict[str, rr.VideoCodec] = {"h264": rr.VideoCodec.H264, "hevc": rr.VideoCodec.H265}
#: Codecs rerun's AssetVideo decodes from an MP4 container.
ASSET_CODECS = frozenset({"h264", "hevc", "av1", "vp9"})
#: Packets per ``send_columns`` call: bounds memory whatever the episode length.
CHUNK = 256
JPEG_QUALITY = 90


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


def log_video(
    rec: rr.RecordingStream,
    entity: str,
    path: Path,
    times: SampleTimes,
    *,
    segment: VideoSegment | None = None,
    prefer: VideoMethod | None = None,
    episode: str | None = None,
    stream: str | None = None,
    hevc_to_av1: bool = False,
) -> VideoLog:
    """Log one video (or one episode's segment of a shared file) on ``entity``.

    Frame ``k`` in presentation order goes to ``times[k]``; when the video and ``times``
    disagree in length only the common prefix is logged (``VideoLog`` reports both).
    ``hevc_to_av1`` re-encodes an HEVC video to AV1 (for web viewers without HEVC).
    """
    scan = scan_video(path, segment=segment, episode=episode, stream=stream)
    method = choose_method(scan, prefer)
    if hevc_to_av1 and scan.codec == "hevc" and method is not VideoMethod.IMAGE:
        method = VideoMethod.AV1
    n = min(scan.frames, len(times))
    times = times.head(n)
    if method is VideoMethod.AV1:
        from tacdata.view.reencode import log_av1

        n = log_av1(rec, entity, _decoded_images(scan, episode=episode, stream=stream), times)
    elif method is VideoMethod.STREAM:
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
        asset = rr.AssetVideo(
            contents=remux_segment(scan, episode=episode, stream=stream), media_type="video/mp4"
        )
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


def _decoded_images(scan: VideoScan, *, episode: str | None, stream: str | None) -> Iterator[np.ndarray]:
    """Decode the selected frames one at a time, in presentation order."""
    wanted = set(scan.pts.tolist())
    try:
        with av.open(str(scan.path)) as container:
            vs = container.streams.video[0]
            set_threads(vs.codec_context, True)
            if scan.seek_pts > 0:
                container.seek(scan.seek_pts, stream=vs, backward=True, any_frame=False)
            for frame in container.decode(vs):
                if frame.pts in wanted:
                    wanted.discard(frame.pts)
                    yield frame.to_ndarray(format="rgb24")
                    if not wanted:
                        return
    except GeneratorExit:
        raise  # closed early: nothing to report
    except FFMPEG_ERRORS as exc:
        raise decode_error(
            exc,
            "video decode failed",
            hint="the file is corrupt or truncated",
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
