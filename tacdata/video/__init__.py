"""Streaming video decode and encode on PyAV (no system FFmpeg needed)."""

from tacdata.video.decode import DecodedFrame, count_frames, iter_decoded, iter_segment, probe
from tacdata.video.encode import VideoEncoder, VideoSettings
from tacdata.video.index import IndexCache, VideoIndex
from tacdata.video.segment import VideoSegment, video_segment

__all__ = [
    "DecodedFrame",
    "IndexCache",
    "VideoEncoder",
    "VideoIndex",
    "VideoSegment",
    "VideoSettings",
    "count_frames",
    "iter_decoded",
    "iter_segment",
    "probe",
    "video_segment",
]
