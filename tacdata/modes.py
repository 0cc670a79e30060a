"""The choices a user names, on the command line and in the API, about storing and showing video.

Enums only and no heavy imports, so that the command line types its options with them without
loading PyAV, rerun or LeRobot. Each is re-exported by the domain that acts on it
(:mod:`tacdata.dataset` and :mod:`tacdata.ingest`: :class:`TactileMode`; :mod:`tacdata.view`:
:class:`VideoMethod`, :class:`HevcMode`).
"""

from __future__ import annotations

import enum

__all__ = ["HevcMode", "TactileMode", "VideoChoice", "VideoMethod"]


class TactileMode(enum.StrEnum):
    """How tactile view features are stored (``tacdata ingest --tactile-video``)."""

    ENCODE = "encode"  # decode and re-encode with the tactile settings
    COPY = "copy"  # remux the source bitstream where frames map 1:1 onto the clock


class VideoMethod(enum.StrEnum):
    """How a video reaches the viewer."""

    STREAM = "stream"  # rr.VideoStream: the stored packets, Annex B, no re-encode
    ASSET = "asset"  # rr.AssetVideo (MP4 bytes) + rr.VideoFrameReference per frame
    IMAGE = "image"  # decoded frames as JPEG images (last resort)
    AV1 = "av1"  # HEVC re-encoded to AV1 (rr.AssetVideo), for viewers without HEVC


class VideoChoice(enum.StrEnum):
    """``tacdata view --video``: a preferred :class:`VideoMethod`, or ``auto``."""

    AUTO = "auto"  # the best method the stored codec allows
    STREAM = VideoMethod.STREAM.value
    ASSET = VideoMethod.ASSET.value
    IMAGE = VideoMethod.IMAGE.value

    @property
    def method(self) -> VideoMethod | None:
        """The preferred method (``None``: automatic)."""
        return None if self is VideoChoice.AUTO else VideoMethod(self.value)


class HevcMode(enum.StrEnum):
    """What ``view`` does with HEVC videos (``tacdata view --hevc``)."""

    AUTO = "auto"  # AV1 when serving to a web viewer, else keep
    KEEP = "keep"  # the native viewer plays HEVC
    AV1 = "av1"  # re-encode for web viewers (most browsers cannot decode HEVC)
