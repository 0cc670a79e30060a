"""Compressed video carried one packet per message (``foxglove.CompressedVideo``).

Packets are Annex B H.264/H.265 access units (AV1 and VP9 decode too). Frames are decoded with
a PyAV :class:`av.CodecContext` fed one packet per message; each packet's ``pts`` is its message
index, so a decoded frame maps back to the message it came from and keyframes are taken from
the decoded frames' own flags. A packet that yields no frame (corrupt or truncated data) is an
error, never a silently shorter stream.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import av
import numpy as np
from av.video.codeccontext import VideoCodecContext

from tacdata.errors import DecodeError
from tacdata.video.decode import set_threads
from tacdata.video.errors import FFMPEG_ERRORS, decode_error
from tacdata.video.scale import ScaleTo, frame_to_array

__all__ = ["CODECS", "Packet", "PacketDecoder", "codec_of", "is_keyframe"]

#: Foxglove ``format`` values to FFmpeg decoder names.
CODECS: dict[str, str] = {
    "h264": "h264",
    "avc": "h264",
    "h265": "hevc",
    "hevc": "hevc",
    "vp9": "vp9",
    "av1": "libdav1d",
}
#: Codecs whose packets can be remuxed (their keyframes are found by parsing NAL unit types).
REMUXABLE = ("h264", "hevc")


@dataclass(frozen=True)
class Packet:
    """One compressed video packet of a message stream (for remuxing without re-encoding).

    Attributes:
        index: Position of the packet (and its frame) in the stream, from 0.
        time_ns: Timestamp of the message in nanoseconds (per the stream's time source).
        data: The Annex B access unit.
        keyframe: Whether the packet holds an IDR/IRAP picture (from its NAL unit types).
        codec: FFmpeg codec name, ``h264`` or ``hevc``.
    """

    index: int
    time_ns: int
    data: bytes
    keyframe: bool
    codec: str


def codec_of(fmt: str) -> str:
    """The FFmpeg decoder name for a Foxglove video ``format`` (``h264``, ``h265``, ``vp9``, ``av1``).

    Raises:
        DecodeError: Unknown format.
    """
    codec = CODECS.get(str(fmt).strip().lower())
    if codec is None:
        raise DecodeError(
            f"compressed video format {fmt!r} is not supported (supported: {', '.join(CODECS)})"
        )
    return codec


def _nal_types(data: bytes, codec: str) -> Iterator[int]:
    """NAL unit types of an Annex B access unit."""
    start = data.find(b"\x00\x00\x01")
    while start >= 0 and start + 3 < len(data):
        header = data[start + 3]
        yield (header & 0x1F) if codec == "h264" else (header >> 1) & 0x3F
        start = data.find(b"\x00\x00\x01", start + 3)


def is_keyframe(data: bytes, codec: str) -> bool:
    """Whether an Annex B access unit holds an H.264 IDR (type 5) or H.265 IRAP (16-23) picture."""
    if codec == "h264":
        return any(t == 5 for t in _nal_types(data, codec))
    if codec == "hevc":
        return any(16 <= t <= 23 for t in _nal_types(data, codec))
    return False


class PacketDecoder:
    """Decode a packet stream to RGB frames, checking that every packet gives exactly one frame.

    Args:
        codec: FFmpeg decoder name (from :func:`codec_of`).
        threads: Let FFmpeg decode with frame threads.
        context: ``episode``/``stream``/``file`` for error messages.
        time_of: Packet index to its time in nanoseconds from the episode start, for error messages.
        size: ``(width, height)`` to scale frames to while converting them; ``None``: as stored.
    """

    def __init__(
        self,
        codec: str,
        *,
        threads: bool = True,
        context: dict[str, Any] | None = None,
        time_of: Callable[[int], int | None] | None = None,
        size: ScaleTo | None = None,
    ) -> None:
        self.codec = codec
        self._size = size
        self._context = context or {}
        self._time_of = time_of or (lambda i: None)
        try:
            ctx = av.CodecContext.create(codec, "r")
        except (av.error.FFmpegError, ValueError) as exc:  # a capability probe, not a bad stream
            raise self._error(f"no {codec} decoder in this PyAV build ({exc})", None) from exc
        if not isinstance(ctx, VideoCodecContext):
            raise self._error(f"{codec} is not a video codec", None)
        self._ctx = ctx
        set_threads(self._ctx, threads)
        self._next = 0
        self._sent = 0

    def decode(self, data: bytes | memoryview) -> Iterator[tuple[int, np.ndarray, bool]]:
        """Feed the next packet; yield ``(index, rgb, keyframe)`` for every frame now ready.

        Raises:
            DecodeError: FFmpeg rejects the packet, or an earlier packet produced no frame.
        """
        packet = av.Packet(bytes(data))
        packet.pts = packet.dts = self._sent
        self._sent += 1
        try:
            frames = self._ctx.decode(packet)
        except FFMPEG_ERRORS as exc:
            raise self._ffmpeg_error(
                exc, f"{self.codec} packet {self._sent - 1} does not decode", self._sent - 1
            ) from exc
        yield from self._emit(frames)

    def flush(self) -> Iterator[tuple[int, np.ndarray, bool]]:
        """Drain the decoder at the end of the stream; every packet must have produced a frame."""
        try:
            frames = self._ctx.decode(None)
        except FFMPEG_ERRORS as exc:
            raise self._ffmpeg_error(exc, f"{self.codec} stream does not decode at its end", None) from exc
        yield from self._emit(frames)
        if self._next != self._sent:
            raise self._error(
                f"{self.codec} packets {self._next}..{self._sent - 1} produced no frame "
                "(corrupt or truncated video data)",
                self._next,
            )

    def _emit(self, frames: list[av.VideoFrame]) -> Iterator[tuple[int, np.ndarray, bool]]:
        for frame in frames:
            pts = frame.pts if frame.pts is not None else self._next
            if pts != self._next:
                raise self._error(
                    f"{self.codec} packet {self._next} produced no frame (corrupt or truncated video "
                    f"data; the decoder resumed at packet {pts})",
                    self._next,
                )
            self._next += 1
            yield pts, frame_to_array(frame, size=self._size), bool(frame.key_frame)

    def _time_s(self, index: int | None) -> float | None:
        time_ns = self._time_of(index) if index is not None else None
        return time_ns / 1e9 if time_ns is not None else None

    def _error(self, message: str, index: int | None) -> DecodeError:
        return DecodeError(message, time_s=self._time_s(index), **self._context)

    def _ffmpeg_error(self, exc: BaseException, what: str, index: int | None) -> DecodeError:
        return decode_error(
            exc, what, hint="corrupt or truncated video data", time_s=self._time_s(index), **self._context
        )
