"""Time series logged column-wise: one ``send_columns`` call per entity, whatever its length."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from tacdata.view.timeline import SampleTimes

__all__ = ["PlotSpec", "SeriesExtent", "log_plots", "log_points", "log_series", "log_strip"]


@dataclass(frozen=True)
class SeriesExtent:
    """Value range and legend size of one plotted entity (the blueprint sizes its y axis by it).

    Attributes:
        lo: Smallest finite value logged (``nan`` when none).
        hi: Largest finite value logged (``nan`` when none).
        names: Legend entries the entity adds.
    """

    lo: float
    hi: float
    names: int

    @classmethod
    def of(cls, values: np.ndarray, names: int) -> SeriesExtent:
        """The extent of an array of values (NaNs ignored)."""
        finite = np.asarray(values, dtype=np.float64)
        finite = finite[np.isfinite(finite)]
        if finite.size == 0:
            return cls(float("nan"), float("nan"), names)
        return cls(float(finite.min()), float(finite.max()), names)


@dataclass(frozen=True)
class PlotSpec:
    """Which columns of a source (table or dataset feature) go to which plot entity.

    Attributes:
        source: Table (raw stream) or feature (dataset) name.
        columns: Columns plotted, one series each.
        entity: Entity path of the plot.
        scale: Factor from stored to displayed units (one per column, or one for all).
        names: Series names in the legend (default: the column names).
    """

    source: str
    columns: tuple[str, ...]
    entity: str
    scale: float | tuple[float, ...] = 1.0
    names: tuple[str, ...] | None = None


#: Columns never plotted as leftovers: a ``gripper`` outside the spec'd plots repeats the
#: measured width (the Flexiv eef pose CSV carries it too).
_NOT_LEFTOVER = frozenset({"gripper"})


def log_plots(
    rec: rr.RecordingStream,
    sources: Mapping[str, tuple[Mapping[str, np.ndarray], SampleTimes]],
    specs: Sequence[PlotSpec],
    *,
    other_root: str,
    extents: dict[str, SeriesExtent] | None = None,
) -> list[str]:
    """Log every spec whose columns exist, then each source's leftover columns under ``other_root``.

    ``extents`` (when given) receives each logged entity's :class:`SeriesExtent`.
    """
    extents = extents if extents is not None else {}
    logged: list[str] = []
    used: dict[str, set[str]] = {name: set() for name in sources}
    for spec in specs:
        if spec.source not in sources:
            continue
        columns, times = sources[spec.source]
        if not all(c in columns for c in spec.columns):
            continue
        values = np.stack([np.asarray(columns[c], dtype=np.float64) for c in spec.columns], axis=1)
        scale = np.asarray(spec.scale, dtype=np.float64)
        extents[spec.entity] = log_series(
            rec, spec.entity, values * scale, times, names=spec.names or spec.columns
        )
        used[spec.source].update(spec.columns)
        logged.append(spec.entity)
    for name, (columns, times) in sources.items():
        rest = [c for c in columns if c not in used[name] and c not in _NOT_LEFTOVER]
        if not rest:
            continue
        entity = f"{other_root}/{name.strip('/')}"
        values = np.stack([np.asarray(columns[c], dtype=np.float64) for c in rest], axis=1)
        extents[entity] = log_series(rec, entity, values, times, names=rest)
        logged.append(entity)
    return logged


def log_series(
    rec: rr.RecordingStream,
    entity: str,
    values: np.ndarray,
    times: SampleTimes,
    *,
    names: Sequence[str],
    colors: Sequence[tuple[int, int, int]] | None = None,
) -> SeriesExtent:
    """Log an ``(N,)`` or ``(N, K)`` array as ``K`` named line series on one entity."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None]
    n = min(len(values), len(times))
    style = rr.SeriesLines(names=list(names), colors=list(colors) if colors else None)
    rec.log(entity, style, static=True)
    rec.send_columns(entity, indexes=times.head(n).columns(), columns=rr.Scalars.columns(scalars=values[:n]))
    return SeriesExtent.of(values[:n], len(names))


def log_points(
    rec: rr.RecordingStream,
    entity: str,
    values: np.ndarray,
    times: SampleTimes,
    *,
    name: str,
    color: tuple[int, int, int],
    marker: rr.components.MarkerShapeLike = "cross",
    size: float = 4.0,
) -> SeriesExtent:
    """Log an ``(N,)`` array as one series of markers (no connecting line)."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    style = rr.SeriesPoints(names=name, colors=[color], markers=marker, marker_sizes=size)
    rec.log(entity, style, static=True)
    if len(values) > 0:
        rec.send_columns(entity, indexes=times.columns(), columns=rr.Scalars.columns(scalars=values))
    return SeriesExtent.of(values, 1)


def log_strip(
    rec: rr.RecordingStream,
    root: str,
    labels: Sequence[str],
    times: SampleTimes,
    *,
    colors: dict[str, tuple[int, int, int]],
    order: Sequence[str],
) -> dict[str, SeriesExtent]:
    """Log a categorical state per sample as a coloured strip: one marker series per label.

    Each label gets its own entity ``root/<label>`` (so it has its own colour and legend
    entry), drawn as square markers at a level given by its place in ``order``. Every
    label's extent spans all levels, so the strip keeps its rows whichever labels occur.
    """
    labels_arr = np.asarray(labels)
    extents: dict[str, SeriesExtent] = {}
    for level, label in enumerate(order):
        at = np.flatnonzero(labels_arr == label)
        if len(at) == 0:
            continue
        sub = SampleTimes(times.frame_index[at], times.time_ns[at])
        value = np.full(len(at), float(len(order) - 1 - level))
        log_points(
            rec, f"{root}/{label}", value, sub, name=label, color=colors[label], marker="square", size=3.0
        )
        extents[f"{root}/{label}"] = SeriesExtent(0.0, float(len(order) - 1), 1)
    return extents
