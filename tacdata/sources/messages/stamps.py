"""Read a message's header stamp straight from its bytes, without decoding the payload.

Timing a video stream needs only each message's stamp; decoding a whole image message for it
costs far more than the stamp is worth. For the layouts tacdata knows the stamp's offset:
ROS 2 CDR and ROS 1 messages whose first field is ``std_msgs/Header`` or a ``time``
(Foxglove's ROS messages), and Foxglove protobuf messages whose field 1 is the timestamp.
Anything else returns ``None`` and is decoded in full.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from tacdata.sources.messages.types import normalize_type

__all__ = ["stamp_reader"]

#: Types whose first field is ``std_msgs/Header``.
_HEADER_FIRST = {"sensor_msgs/Image", "sensor_msgs/CompressedImage", "sensor_msgs/JointState"}
#: Foxglove types whose first field is the ``timestamp`` (ROS message and protobuf alike).
_TIME_FIRST = {"CompressedVideo", "RawImage", "CompressedImage"}


def stamp_reader(encoding: str, msgtype: str) -> Callable[[bytes], int | None] | None:
    """A function ``bytes -> stamp_ns | None`` for this channel, or ``None`` if unknown."""
    name = normalize_type(msgtype)
    package, _, short = name.partition("/")
    foxglove = package in ("foxglove", "foxglove_msgs") and short in _TIME_FIRST
    if encoding == "protobuf" and package == "foxglove" and short in _TIME_FIRST:
        return _protobuf_stamp
    if encoding == "cdr" and (name in _HEADER_FIRST or (foxglove and package == "foxglove_msgs")):
        return _cdr_stamp
    if encoding == "ros1" and name in _HEADER_FIRST:
        return lambda data: _ros1_stamp(data, 4)
    if encoding == "ros1" and foxglove and package == "foxglove_msgs":
        return lambda data: _ros1_stamp(data, 0)
    return None


def _cdr_stamp(data: bytes) -> int | None:
    if len(data) < 12:
        return None
    sec, nsec = struct.unpack_from("<iI" if data[1] else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec or None


def _ros1_stamp(data: bytes, offset: int) -> int | None:
    if len(data) < offset + 8:
        return None
    sec, nsec = struct.unpack_from("<II", data, offset)
    return sec * 1_000_000_000 + nsec or None


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if byte < 0x80:
            return value, pos
        shift += 7


def _protobuf_stamp(data: bytes) -> int | None:
    """Field 1 (``google.protobuf.Timestamp``: seconds = 1, nanos = 2) when it comes first."""
    if not data or data[0] != 0x0A:
        return None
    try:
        length, pos = _varint(data, 1)
        end = pos + length
        seconds = nanos = 0
        while pos < end:
            tag, pos = _varint(data, pos)
            value, pos = _varint(data, pos)
            if tag == 0x08:
                seconds = value - (1 << 64) if value >= 1 << 63 else value
            elif tag == 0x10:
                nanos = value
            else:
                return None
    except IndexError:
        return None
    return seconds * 1_000_000_000 + nanos or None
