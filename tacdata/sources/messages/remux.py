"""Write a topic's H.264/H.265 packets into an MP4 without re-encoding (ingest's copy mode).

The packets are the recorded Annex B access units (:meth:`MessageEpisode.iter_packets`); the
MP4 gets the parameter sets of the first keyframe as extradata and timestamps ``index / fps``,
so every frame, keyframe and codec artifact of the recording is kept bit for bit.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from fractions import Fraction
from pathlib import Path

import av

from tacdata.errors import DecodeError
from tacdata.sources.messages.video import Packet, PacketDecoder

__all__ = ["write_packets_mp4"]

#: Parameter-set NAL unit types: H.264 SPS/PPS, H.265 VPS/SPS/PPS.
_PARAMETER_SETS = {"h264": (7, 8), "hevc": (32, 33, 34)}


def write_packets_mp4(
    packets: Iterable[Packet], dst: Path, *, fps: int, frames: int | None = None, stream: str | None = None
) -> int:
    """Mux ``packets`` into the new MP4 ``dst`` at ``fps``; return how many were written.

    Raises:
        DecodeError: No packet, the first packet is not a keyframe, codecs change, or the
            count differs from ``frames``.
    """
    it = iter(packets)
    first = next(it, None)
    if first is None:
        raise DecodeError("no video packets to write", stream=stream, file=dst)
    if not first.keyframe:
        raise DecodeError("the first packet is not a keyframe; the stream cannot start there", stream=stream)
    width, height = _size(first)
    written = 0
    rate = Fraction(1, fps)
    with av.open(str(dst), mode="w") as out:
        vs = out.add_stream(first.codec, rate=fps)
        if not isinstance(vs, av.VideoStream):
            raise DecodeError(f"{first.codec} is not a video codec", stream=stream)
        vs.width, vs.height = width, height
        vs.time_base = rate
        vs.codec_context.extradata = _parameter_sets(first.data, first.codec)
        for p in _chain(first, it):
            if p.codec != first.codec:
                raise DecodeError(
                    f"codec changes from {first.codec} to {p.codec} at packet {p.index}", stream=stream
                )
            packet = av.Packet(p.data)
            packet.stream = vs
            packet.pts = packet.dts = written
            packet.time_base = rate
            packet.is_keyframe = p.keyframe
            out.mux(packet)
            written += 1
    if frames is not None and written != frames:
        raise DecodeError(f"wrote {written} packets for {frames} frames", stream=stream, file=dst)
    return written


def _chain(first: Packet, rest: Iterator[Packet]) -> Iterator[Packet]:
    yield first
    yield from rest


def _size(first: Packet) -> tuple[int, int]:
    decoder = PacketDecoder(first.codec, threads=False)
    frames = [*decoder.decode(first.data), *decoder.flush()]
    h, w = frames[0][1].shape[:2]
    return w, h


def _parameter_sets(data: bytes, codec: str) -> bytes:
    """The Annex B parameter-set NAL units of a keyframe (the MP4 muxer turns them into avcC/hvcC)."""
    starts = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        starts.append(i + 3)
        i = data.find(b"\x00\x00\x01", i + 3)
    out = []
    for a, b in zip(starts, [*starts[1:], len(data) + 3], strict=True):
        nal = data[a : b - 3].rstrip(b"\x00")
        kind = (nal[0] & 0x1F) if codec == "h264" else (nal[0] >> 1) & 0x3F
        if kind in _PARAMETER_SETS[codec]:
            out.append(b"\x00\x00\x00\x01" + nal)
    return b"".join(out)
