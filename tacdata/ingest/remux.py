"""Remux a source video bitstream onto the control clock without re-encoding (copy mode).

Used for tactile views whose frames map 1:1 onto the control ticks: the original HEVC
packets (and so the original keyframes and codec artifacts the Q2 diagnostic studies) are
kept, and only their timestamps are rewritten to ``frame_index / fps``.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av

from tacdata.errors import DecodeError
from tacdata.video.errors import FFMPEG_ERRORS, decode_error
from tacdata.video.index import VideoIndex

__all__ = ["CONTAINER_SUFFIXES", "can_remux", "remux"]

#: Source files PyAV can demux packet by packet.
CONTAINER_SUFFIXES = (".mp4", ".mkv", ".mov", ".m4v", ".avi", ".webm")


def can_remux(path: Path) -> str | None:
    """``None`` when ``path`` can be remuxed, else the reason it cannot."""
    if path.suffix.lower() not in CONTAINER_SUFFIXES or not path.is_file():
        return f"{path.name} is not a video container file"
    try:
        index = VideoIndex.read(path)
    except DecodeError as exc:
        return exc.message
    if index.reorders:
        return "the stream has B-frames (presentation order differs from decode order)"
    return None


def remux(src: Path, dst: Path, *, fps: int, frames: int, stream: str, episode: str) -> int:
    """Copy the first video stream of ``src`` into MP4 ``dst`` with pts ``0..frames-1`` at ``fps``.

    Returns the number of packets written.

    Raises:
        DecodeError: The source cannot be demuxed or holds a different number of frames.
    """
    written = 0
    try:
        with av.open(str(src)) as inp, av.open(str(dst), mode="w") as out:
            vs = inp.streams.video[0]
            os_ = out.add_stream_from_template(template=vs, opaque=True)
            os_.time_base = Fraction(1, fps)
            for packet in inp.demux(vs):
                if packet.size == 0:
                    continue
                if written >= frames:
                    written += 1
                    continue
                packet.stream = os_
                packet.time_base = Fraction(1, fps)
                packet.pts = written
                packet.dts = written
                packet.duration = 1
                out.mux(packet)
                written += 1
    except FFMPEG_ERRORS as exc:
        raise decode_error(exc, "cannot remux video", episode=episode, stream=stream, file=src) from exc
    if written != frames:
        raise DecodeError(
            f"copy mode: the source has {written} packets but {frames} frames were expected",
            episode=episode,
            stream=stream,
            file=src,
        )
    return written
