"""Uniform access to decoded messages, whatever decoded them.

Decoders return different objects: ``mcap_ros2`` dynamic classes and ``rosbags`` dataclasses
(attributes), protobuf messages (attributes), JSON (dicts, bytes as base64 strings). These
helpers hide the difference so converters are written once.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["as_bytes", "as_floats", "get", "stamp_ns"]

_MISSING = object()


def get(msg: Any, name: str, default: Any = None) -> Any:
    """Field ``name`` of a decoded message (attribute or dict key), or ``default``."""
    if isinstance(msg, dict):
        return msg.get(name, default)
    value = getattr(msg, name, _MISSING)
    return default if value is _MISSING else value


def stamp_ns(msg: Any) -> int | None:
    """The message's own timestamp in nanoseconds (``header.stamp`` or Foxglove ``timestamp``).

    ``None`` when the message has no stamp or it is zero (an unset stamp).
    """
    header = get(msg, "header")
    stamp = get(header, "stamp") if header is not None else get(msg, "timestamp")
    if stamp is None:
        return None
    value = _time_ns(stamp)
    return value if value else None


def _time_ns(stamp: Any) -> int | None:
    if isinstance(stamp, int | np.integer):
        return int(stamp)
    sec = next((v for n in ("sec", "seconds", "secs") if (v := get(stamp, n)) is not None), None)
    if sec is None:
        return None
    nsec = next((v for n in ("nanosec", "nsec", "nanos", "nsecs") if (v := get(stamp, n)) is not None), 0)
    return int(sec) * 1_000_000_000 + int(nsec or 0)


def as_bytes(value: Any) -> bytes | memoryview:
    """A byte payload as bytes: passes bytes/arrays through, decodes base64 text (JSON)."""
    if isinstance(value, bytes | memoryview):
        return value
    if isinstance(value, bytearray):
        return memoryview(value)
    if isinstance(value, np.ndarray):
        return np.ascontiguousarray(value).view(np.uint8).reshape(-1).data
    if isinstance(value, str):
        return base64.b64decode(value)
    if isinstance(value, Sequence):
        return bytes(value)
    raise TypeError(f"expected a byte payload, found {type(value).__name__}")


def as_floats(value: Any) -> np.ndarray:
    """A numeric sequence (list, tuple, array) as a float64 array."""
    if value is None:
        return np.zeros(0, dtype=np.float64)
    return np.asarray(value, dtype=np.float64).reshape(-1)
