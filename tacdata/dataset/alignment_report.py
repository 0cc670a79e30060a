"""The alignment report stored with each episode's provenance: how every stream met the clock.

Ingest builds it (:mod:`tacdata.ingest.episode`) from the numeric tables' row matching and each
camera's :class:`~tacdata.align.StreamAlignment`; it is stored as JSON inside the provenance
column of ``meta/episodes`` (:meth:`AlignmentReport.to_dict`) and read back by
:meth:`AlignmentReport.from_dict`, which also takes the records of older datasets.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["AlignmentReport", "ClockReport", "StreamReport", "TableReport"]


def _records(value: Any) -> dict[str, Mapping[str, Any]]:
    """The mapping entries of a stored ``{name: record}`` (anything else in it skipped)."""
    if not isinstance(value, Mapping):
        return {}
    return {str(k): v for k, v in value.items() if isinstance(v, Mapping)}


def _float(value: Any) -> float:
    return float(value) if value is not None else 0.0


@dataclass(frozen=True)
class ClockReport:
    """The control clock of an episode.

    Attributes:
        stream: The stream whose times are the control ticks.
        ticks: Control ticks (the episode's frames).
        tolerance_ms: How far a frame may sit from its tick.
        timestamps: Whether the clock has timestamps (else index alignment).
    """

    stream: str
    ticks: int
    tolerance_ms: float
    timestamps: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "stream": self.stream,
            "ticks": self.ticks,
            "tolerance_ms": self.tolerance_ms,
            "timestamps": self.timestamps,
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> ClockReport:
        return cls(
            stream=str(doc.get("stream") or ""),
            ticks=int(doc.get("ticks") or 0),
            tolerance_ms=_float(doc.get("tolerance_ms")),
            timestamps=bool(doc.get("timestamps")),
        )


@dataclass(frozen=True)
class TableReport:
    """How one numeric table's rows met the clock.

    Attributes:
        rows: Rows of the table.
        method: ``timestamps`` (matched by time to a grid or camera clock) or ``index``.
        max_offset_ms: Largest |row time - tick time| (index method with timestamps, and rows
            matched to a table clock by timestamps).
        held: Ticks that held the previous row (rows matched to a table clock by timestamps).
    """

    rows: int
    method: str
    max_offset_ms: float | None = None
    held: int | None = None

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"rows": self.rows, "method": self.method}
        if self.max_offset_ms is not None:
            doc["max_offset_ms"] = self.max_offset_ms
        if self.held is not None:
            doc["held"] = self.held
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> TableReport:
        offset, held = doc.get("max_offset_ms"), doc.get("held")
        return cls(
            rows=int(doc.get("rows") or 0),
            method=str(doc.get("method") or ""),
            max_offset_ms=float(offset) if offset is not None else None,
            held=int(held) if held is not None else None,
        )


@dataclass(frozen=True)
class StreamReport:
    """How one camera stream was mapped onto the control ticks (no per-tick arrays).

    Attributes:
        stream: Stream name.
        frames: Frames the stream has.
        matched: Ticks that got a frame within tolerance.
        held: Ticks filled by holding a neighbouring frame.
        dropped: Source frames no tick uses.
        max_offset_ms: Largest |frame time - tick time| over matched ticks.
        max_hold_run: Longest run of consecutive held ticks.
        method: ``timestamps`` or ``index``.
        warnings: Notes (length mismatches under index alignment).
    """

    stream: str
    frames: int
    matched: int
    held: int
    dropped: int
    max_offset_ms: float
    max_hold_run: int
    method: str
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "stream": self.stream,
            "frames": self.frames,
            "matched": self.matched,
            "held": self.held,
            "dropped": self.dropped,
            "max_offset_ms": self.max_offset_ms,
            "max_hold_run": self.max_hold_run,
            "method": self.method,
            "warnings": list(self.warnings),
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> StreamReport:
        return cls(
            stream=str(doc.get("stream") or ""),
            frames=int(doc.get("frames") or 0),
            matched=int(doc.get("matched") or 0),
            held=int(doc.get("held") or 0),
            dropped=int(doc.get("dropped") or 0),
            max_offset_ms=_float(doc.get("max_offset_ms")),
            max_hold_run=int(doc.get("max_hold_run") or 0),
            method=str(doc.get("method") or ""),
            warnings=tuple(str(w) for w in doc.get("warnings") or ()),
        )


@dataclass(frozen=True)
class AlignmentReport:
    """An episode's alignment: its clock, every numeric table and every camera stream.

    Attributes:
        clock: The control clock (``None`` in a report that lacks it).
        tables: Per numeric table, how its rows met the clock.
        streams: Per camera stream, how its frames met the clock.
    """

    clock: ClockReport | None = None
    tables: dict[str, TableReport] = field(default_factory=dict)
    streams: dict[str, StreamReport] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The stored JSON record (``{}`` for an empty report)."""
        if self.clock is None and not self.tables and not self.streams:
            return {}
        return {
            "clock": self.clock.to_dict() if self.clock is not None else None,
            "tables": {k: v.to_dict() for k, v in self.tables.items()},
            "streams": {k: v.to_dict() for k, v in self.streams.items()},
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> AlignmentReport:
        clock = doc.get("clock")
        return cls(
            clock=ClockReport.from_dict(clock) if isinstance(clock, Mapping) else None,
            tables={str(k): TableReport.from_dict(v) for k, v in _records(doc.get("tables")).items()},
            streams={str(k): StreamReport.from_dict(v) for k, v in _records(doc.get("streams")).items()},
        )
