"""Encode frames to MP4 as they arrive (streaming; one frame in memory)."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from types import TracebackType

import av
import numpy as np

from tacdata.errors import TacdataError
from tacdata.video.ffmpeg_log import no_python_log_callback

__all__ = ["VideoEncoder", "VideoSettings"]


@dataclass(frozen=True)
class VideoSettings:
    """Codec settings of one video stream.

    Defaults are LeRobot 0.4.4's: libsvtav1, yuv420p, crf 30, GOP 2.

    Attributes:
        codec: FFmpeg encoder name (``libsvtav1``, ``libx264``, ``libx265``, ...).
        pix_fmt: Pixel format of the encoded stream.
        crf: Constant rate factor; ignored when ``bitrate`` is set.
        gop: Keyframe interval in frames.
        bitrate: Target bitrate in bit/s, or ``None`` for CRF.
        bframes: Number of B-frames (0: none, so decode order is presentation order).
        scenecut: Let the encoder insert keyframes at scene cuts (x264/x265 only).
        options: Extra encoder options passed verbatim.
    """

    codec: str = "libsvtav1"
    pix_fmt: str = "yuv420p"
    crf: int | None = 30
    gop: int = 2
    bitrate: int | None = None
    bframes: int = 0
    scenecut: bool = True
    options: dict[str, str] = field(default_factory=dict)

    def encoder_options(self) -> dict[str, str]:
        """Options in the form the FFmpeg encoder expects."""
        opts: dict[str, str] = {}
        if self.codec == "libx265":
            params = [f"keyint={self.gop}", f"min-keyint={self.gop}", f"bframes={self.bframes}"]
            params.append("log-level=error")
            if not self.scenecut:
                params.append("scenecut=0")
            if self.bitrate is not None:
                params.append(f"bitrate={self.bitrate // 1000}")
            elif self.crf is not None:
                params.append(f"crf={self.crf}")
            opts["x265-params"] = ":".join(params)
        elif self.codec == "libsvtav1":
            opts["g"] = str(self.gop)
            if self.crf is not None and self.bitrate is None:
                opts["crf"] = str(self.crf)
            opts["preset"] = opts.get("preset", "12")
        else:
            opts["g"] = str(self.gop)
            opts["bf"] = str(self.bframes)
            if self.crf is not None and self.bitrate is None:
                opts["crf"] = str(self.crf)
            if self.codec == "libx264":
                opts["preset"] = "veryfast"
                if not self.scenecut:
                    opts["sc_threshold"] = "0"
        opts.update(self.options)
        return opts


class VideoEncoder:
    """Write RGB frames to an MP4 file one at a time.

    Use as a context manager; the file is complete only after :meth:`close`.
    """

    def __init__(self, path: Path, *, width: int, height: int, fps: int, settings: VideoSettings) -> None:
        self.path = Path(path)
        self.frames = 0
        no_python_log_callback()  # encoder threads must not log through Python (it deadlocks)
        self._container: av.container.OutputContainer | None = av.open(str(self.path), mode="w")
        stream = self._container.add_stream(settings.codec, rate=fps, options=settings.encoder_options())
        if not isinstance(stream, av.VideoStream):
            self._container.close()
            raise TacdataError(
                f"{settings.codec!r} is not a video encoder; choose one such as libsvtav1 or libx265",
                file=self.path,
            )
        stream.width = width
        stream.height = height
        stream.pix_fmt = settings.pix_fmt
        stream.time_base = Fraction(1, fps)
        if settings.bitrate is not None:
            stream.bit_rate = settings.bitrate
        if settings.codec not in ("libx265", "libsvtav1"):
            stream.codec_context.gop_size = settings.gop
        self._stream = stream

    def write(self, image: np.ndarray) -> None:
        """Encode one ``(H, W, 3)`` uint8 RGB frame."""
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
        frame.pts = self.frames
        container = self._open_container()
        for packet in self._stream.encode(frame):
            container.mux(packet)
        self.frames += 1

    def _open_container(self) -> av.container.OutputContainer:
        if self._container is None:
            raise TacdataError("frame written after the encoder was closed", file=self.path)
        return self._container

    def close(self) -> None:
        """Flush the encoder and finish the file."""
        if self._container is None:
            return
        for packet in self._stream.encode(None):
            self._container.mux(packet)
        self._container.close()
        self._container = None

    def __enter__(self) -> VideoEncoder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
