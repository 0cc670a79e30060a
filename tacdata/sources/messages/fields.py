"""Uniform access to decoded messages, whatever decoded them.

Decoders return different objects: ``mcap_ros2`` dynamic classes and ``rosbags`` dataclasses
(attributes), protobuf messages (attributes), JSON (dicts, bytes as base64 strings). These
helpers hide the difference so converters are written once; :class:`NumericLayout` finds the
numbers of a message of any type (a rig's own ``FrankaState``, a gripper's status).
"""

from __future__ import annotations

import base64
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["MAX_NUMBERS", "NumericLayout", "as_bytes", "as_floats", "get", "stamp_ns"]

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


#: Most numbers one message of another type may give (a larger message is a payload, not a row).
MAX_NUMBERS = 4096

_Path = tuple[str | int, ...]


class NumericLayout:
    """Where the numbers of a message of any type are, found from its first message.

    Every number in the message becomes a column named by its field path: nested fields
    joined by ``/`` and array items as ``[i]`` (``q[0]``, ``gripper/width``,
    ``points[1]/x``). Left out: strings, byte payloads (``uint8[]``/``byte[]``, bytes), the
    ``header`` (its stamp is the row's time; Foxglove's top-level ``timestamp`` likewise) and
    fields starting with ``_``. Each later
    message is read along the same paths (:meth:`row`), so a variable-length array whose
    length changes is an error, not a silent shift of columns.
    """

    def __init__(self, columns: list[str], entries: list[tuple[_Path, int | None]]) -> None:
        self.columns = columns
        self._entries = entries  # (path, None for a number or the array's length)

    @classmethod
    def of(cls, msg: Any) -> NumericLayout:
        """The layout of ``msg`` (and of every message of its topic)."""
        entries: list[tuple[_Path, int | None]] = []
        _walk(msg, (), entries)
        if get(msg, "header") is None and _time_ns(get(msg, "timestamp")) is not None:
            # Foxglove's types carry their stamp as ``timestamp``: the row's time, like a header
            entries = [e for e in entries if e[0][:1] != ("timestamp",)]
        columns: list[str] = []
        for path, length in entries:
            name = _column(path)
            columns.extend([name] if length is None else [f"{name}[{i}]" for i in range(length)])
            if len(columns) > MAX_NUMBERS:
                raise ValueError(
                    f"the message holds more than {MAX_NUMBERS} numbers (at {name}); it is a payload, "
                    "not a table row"
                )
        return cls(columns, entries)

    def row(self, msg: Any) -> np.ndarray:
        """The numbers of ``msg`` along this layout's paths, as float64.

        Raises:
            ValueError: A field is missing, is not a number, or an array changed length.
        """
        numbers: list[float] = []
        for path, length in self._entries:
            value = msg
            for depth, step in enumerate(path):
                if isinstance(step, int):
                    try:
                        value = value[step]
                    except (IndexError, KeyError, TypeError):
                        raise ValueError(
                            f"list {_column(path[:depth])} has no item {step} (the first message had one); "
                            "a list whose length changes is no table"
                        ) from None
                else:
                    value = get(value, step)
                if value is None:
                    raise ValueError(f"field {_column(path)} is missing")
            if length is None:
                try:
                    numbers.append(float(value))
                except (TypeError, ValueError):
                    raise ValueError(f"field {_column(path)} is not a number: {value!r}") from None
                continue
            try:
                values = as_floats(value)
            except (TypeError, ValueError):
                raise ValueError(f"array {_column(path)} holds values that are not numbers") from None
            if len(values) != length:
                raise ValueError(
                    f"array {_column(path)} has {len(values)} values where the first message had {length}"
                )
            numbers.extend(values.tolist())
        return np.array(numbers, dtype=np.float64)


def _column(path: _Path) -> str:
    name = ""
    for step in path:
        name = f"{name}[{step}]" if isinstance(step, int) else (f"{name}/{step}" if name else step)
    return name


def _is_number(value: Any) -> bool:
    return isinstance(value, bool | int | float | np.number) and not isinstance(value, np.bytes_)


def _walk(value: Any, path: _Path, out: list[tuple[_Path, int | None]]) -> None:
    """Append ``(path, length)`` of every number or numeric array under ``value``."""
    if value is None or isinstance(value, str | bytes | bytearray | memoryview):
        return
    if _is_number(value):
        out.append((path, None))
        return
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf" and value.dtype != np.uint8:  # uint8[]: a byte payload
            out.append((path, int(value.size)))
        return
    if isinstance(value, dict):
        for key, item in value.items():
            if key != "header" and not str(key).startswith("_"):
                _walk(item, (*path, str(key)), out)
        return
    if _is_sequence(value):
        items = list(value)
        if all(_is_number(v) for v in items):
            out.append((path, len(items)))
        else:
            for i, item in enumerate(items):
                _walk(item, (*path, i), out)
        return
    for name in _field_names(value):
        if name != "header" and not name.startswith("_"):
            _walk(getattr(value, name, None), (*path, name), out)


def _is_sequence(value: Any) -> bool:
    """Lists, tuples and protobuf's repeated containers (indexable, sized, not a message)."""
    if isinstance(value, list | tuple):
        return True
    return hasattr(value, "__len__") and hasattr(value, "__getitem__") and not hasattr(value, "DESCRIPTOR")


def _field_names(msg: Any) -> list[str]:
    """The fields of a decoded message: rosbags dataclasses, mcap_ros2 slots, protobuf descriptors."""
    descriptor = getattr(msg, "DESCRIPTOR", None)
    if descriptor is not None and hasattr(descriptor, "fields"):
        return [f.name for f in descriptor.fields]
    if dataclasses.is_dataclass(msg):
        # rosbags' generated classes annotate constants (``DEBUG = 1``) as the string
        # "ClassVar[int]", which dataclasses takes for a field: they are not the message's numbers
        return [
            f.name
            for f in dataclasses.fields(msg)
            if not str(f.type).startswith(("ClassVar", "typing.ClassVar"))
        ]
    slots = getattr(type(msg), "__slots__", None)
    if slots:
        return [slots] if isinstance(slots, str) else list(slots)
    return list(getattr(msg, "__dict__", {}))
