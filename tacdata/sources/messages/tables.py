"""Numeric messages to table rows, then to a :class:`~tacdata.sources.base.Table`.

Columns: ``sensor_msgs/JointState`` -> ``position/<joint>``, ``velocity/<joint>``,
``effort/<joint>`` (by joint name, never by index; velocity and effort only when recorded),
and ``trajectory_msgs/JointTrajectory`` (a joint command) the same from its first point (the
next target); ``sensor_msgs/Joy`` (a teleop device) -> ``axes[i]``, ``buttons[i]``;
``std_msgs/Float32/Float64/Int*/UInt*/Bool`` -> ``data``; ``std_msgs/*MultiArray`` ->
``data[0]``, ``data[1]``, ...; ``geometry_msgs`` poses, twists, wrenches, accelerations,
vectors, points, quaternions and transforms -> their named fields (:data:`VECTOR_FIELDS`:
``position/x`` .. ``orientation/w`` for a pose, so ``field: position`` keeps ``x``, ``y``,
``z``), stamped or not. Any other type read as a table -> every number in it, by field path
(:class:`~tacdata.sources.messages.fields.NumericLayout`: ``q[0]`` .. ``q[6]``,
``gripper/width``; ``field: q`` keeps the ``q[i]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tacdata.errors import DecodeError
from tacdata.sources.base import Table
from tacdata.sources.messages.fields import NumericLayout, as_floats, get
from tacdata.sources.messages.types import VECTOR_TYPES, MessageKind, normalize_type

__all__ = ["VECTOR_FIELDS", "TableBuilder", "select_field"]

_JOINT_FIELDS = ("position", "velocity", "effort")
_XYZ, _XYZW = ("x", "y", "z"), ("x", "y", "z", "w")
#: The parts of each geometry message: (column prefix, message path, axes).
_PARTS: dict[str, tuple[tuple[str, str, tuple[str, ...]], ...]] = {
    "Pose": (("position", "position", _XYZ), ("orientation", "orientation", _XYZW)),
    "Twist": (("linear", "linear", _XYZ), ("angular", "angular", _XYZ)),
    "Accel": (("linear", "linear", _XYZ), ("angular", "angular", _XYZ)),
    "Wrench": (("force", "force", _XYZ), ("torque", "torque", _XYZ)),
    "Vector3": (("", "", _XYZ),),
    "Point": (("", "", _XYZ),),
    "Quaternion": (("", "", _XYZW),),
}


def _vector_fields(msgtype: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """``(column, path)`` of every number of a geometry message type.

    A stamped message holds the plain one under its own name (``pose``, ``twist``; ``vector``
    for ``Vector3``); a plain vector, point or quaternion has bare ``x``, ``y``, ``z`` columns,
    a stamped one ``point/x`` etc.
    """
    package, name = msgtype.split("/")
    prefix: tuple[str, ...] = ()
    parts: tuple[tuple[str, str, tuple[str, ...]], ...]
    if name == "TransformStamped":
        prefix = ("transform",)
        parts = (("translation", "translation", _XYZ), ("rotation", "rotation", _XYZW))
    else:
        if package.startswith("foxglove"):  # PoseInFrame: a pose under ``pose``
            prefix, name = ("pose",), "Pose"
        elif name.endswith("Stamped"):
            name = name.removesuffix("Stamped")
            prefix = ("vector" if name == "Vector3" else name.lower(),)
        parts = _PARTS[name]
    fields = []
    for column, path, axes in parts:
        label = column or (prefix[-1] if prefix else "")
        for axis in axes:
            fields.append((f"{label}/{axis}" if label else axis, (*prefix, *((path,) if path else ()), axis)))
    return tuple(fields)


#: Columns of each geometry message type and where their numbers are in the message.
VECTOR_FIELDS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    t: _vector_fields(t) for t in VECTOR_TYPES
}


class TableBuilder:
    """Collect rows of one numeric topic; every row must have the same columns.

    Args:
        kind: The topic's message kind (joint state, scalar, array or vector).
        msgtype: The message type; needed for vectors (their columns depend on it).
    """

    def __init__(self, kind: MessageKind, msgtype: str = "") -> None:
        if not kind.is_table:
            raise DecodeError(f"{kind.value} messages are not numeric table rows")
        self.kind = kind
        name = normalize_type(msgtype)
        self._trajectory = name == "trajectory_msgs/JointTrajectory"
        self._joy = name == "sensor_msgs/Joy"
        self._vector = VECTOR_FIELDS.get(normalize_type(msgtype)) if kind is MessageKind.VECTOR else None
        if kind is MessageKind.VECTOR and self._vector is None:
            raise DecodeError(f"{msgtype!r} is not a geometry message tacdata reads")
        self._columns: list[str] | None = [c for c, _ in self._vector] if self._vector else None
        self._layout: NumericLayout | None = None  # FIELDS: found from the first message
        self._joints: list[str] | None = None
        self._fields: list[str] = []
        self._rows: list[np.ndarray] = []
        self._times: list[int] = []

    def add(self, msg: Any, time_ns: int) -> None:
        """Append the row of one decoded message.

        Raises:
            DecodeError: The message's shape differs from the first one (joint names, array length).
        """
        if self.kind is MessageKind.JOINT_STATE:
            row = self._joint_row(_first_point(msg) if self._trajectory else msg)
        elif self.kind is MessageKind.SCALAR:
            row = np.array([float(get(msg, "data", 0.0))])
            self._columns = self._columns or ["data"]
        elif self._vector is not None:
            row = np.array([_number(msg, path) for _, path in self._vector], dtype=np.float64)
        elif self.kind is MessageKind.FIELDS:
            row = self._fields_row(msg)
        else:
            row, columns = _joy_row(msg) if self._joy else _array_row(msg)
            if self._columns is None:
                self._columns = columns
            elif len(row) != len(self._columns):
                raise DecodeError(
                    f"array length changes from {len(self._columns)} to {len(row)} "
                    f"at row {len(self._rows) + 1}"
                )
        self._rows.append(row)
        self._times.append(int(time_ns))

    def _fields_row(self, msg: Any) -> np.ndarray:
        try:
            if self._layout is None:
                self._layout = NumericLayout.of(msg)
                if not self._layout.columns:
                    raise ValueError("the message holds no numbers")
                self._columns = self._layout.columns
            return self._layout.row(msg)
        except ValueError as exc:
            raise DecodeError(f"{exc} (row {len(self._rows) + 1})") from None

    def _joint_row(self, msg: Any) -> np.ndarray:
        names = [str(n) for n in (get(msg, "name") or [])]
        values = {f: as_floats(get(msg, f)) for f in _JOINT_FIELDS}
        if self._joints is None:
            if not names or len(set(names)) != len(names):
                raise DecodeError(f"joint state has no or duplicate joint names: {names}")
            self._joints = names
            self._fields = [f for f in _JOINT_FIELDS if len(values[f]) == len(names)]
            self._columns = [f"{f}/{n}" for f in self._fields for n in names]
        if names != self._joints:
            if sorted(names) != sorted(self._joints):
                raise DecodeError(
                    f"joint names change at row {len(self._rows) + 1}: {names} vs {self._joints} "
                    "(several publishers on one topic? record them on separate topics)"
                )
            order = [names.index(n) for n in self._joints]
        else:
            order = None
        parts = []
        for f in self._fields:
            v = values[f]
            if len(v) != len(names):
                raise DecodeError(
                    f"joint state {f} has {len(v)} values for {len(names)} joints "
                    f"at row {len(self._rows) + 1}"
                )
            parts.append(v[order] if order is not None else v)
        return np.concatenate(parts) if parts else np.zeros(0)

    def __len__(self) -> int:
        return len(self._rows)

    def build(self, name: str, path: Path) -> tuple[Table, int]:
        """The table, rows sorted by time (stable), and how many rows were out of order."""
        columns = self._columns or []
        if not self._rows:
            return Table(
                name=name, path=path, columns={c: np.zeros(0) for c in columns}, time_ns=np.zeros(0, np.int64)
            ), 0
        times = np.asarray(self._times, dtype=np.int64)
        data = np.stack(self._rows)
        backwards = int(np.count_nonzero(np.diff(times) < 0))
        if backwards:
            order = np.argsort(times, kind="stable")
            times, data = times[order], data[order]
        table = Table(
            name=name,
            path=path,
            columns={c: np.ascontiguousarray(data[:, i]) for i, c in enumerate(columns)},
            time_ns=times,
        )
        return table, backwards


def _array_row(msg: Any) -> tuple[np.ndarray, list[str]]:
    row = as_floats(get(msg, "data"))
    return row, [f"data[{i}]" for i in range(len(row))]


def _joy_row(msg: Any) -> tuple[np.ndarray, list[str]]:
    axes, buttons = as_floats(get(msg, "axes")), as_floats(get(msg, "buttons"))
    columns = [f"axes[{i}]" for i in range(len(axes))] + [f"buttons[{i}]" for i in range(len(buttons))]
    return np.concatenate([axes, buttons]), columns


def _first_point(msg: Any) -> dict[str, Any]:
    """A joint trajectory as a joint state: its joint names and its first point's values."""
    points = get(msg, "points") or []
    if not len(points):
        raise DecodeError("joint trajectory has no points")
    point = points[0]
    return {
        "name": get(msg, "joint_names") or [],
        "position": get(point, "positions"),
        "velocity": get(point, "velocities"),
        "effort": get(point, "effort"),
    }


def _number(msg: Any, path: tuple[str, ...]) -> float:
    value = msg
    for name in path:
        value = get(value, name)
        if value is None:
            raise DecodeError(f"message has no field {'.'.join(path)}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise DecodeError(f"field {'.'.join(path)} is not a number: {value!r}") from None


def select_field(table: Table, field: str) -> Table:
    """The columns of one message field: ``position`` of a joint table gives ``j1``, ``j2``, ...

    ``field/<name>`` columns are renamed ``<name>``; ``field`` and ``field[i]`` columns are kept.

    Raises:
        DecodeError: No column belongs to ``field``.
    """
    prefix = f"{field}/"
    columns = {}
    for name, values in table.columns.items():
        if name.startswith(prefix):
            columns[name[len(prefix) :]] = values
        elif name == field or name.startswith(f"{field}["):
            columns[name] = values
    if not columns:
        raise DecodeError(f"no column of field {field!r} (columns: {', '.join(table.columns)})")
    return Table(name=table.name, path=table.path, columns=columns, time_ns=table.time_ns)
