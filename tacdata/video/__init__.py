"""Streaming video decode and encode on PyAV (no system FFmpeg needed)."""

from tacdata.video.decode import DecodedFrame, count_frames, iter_decoded, probe
from tacdata.video.encode import VideoEncoder, VideoSettings

__all__ = ["DecodedFrame", "VideoEncoder", "VideoSettings", "count_frames", "iter_decoded", "probe"]
