"""Time series logged column-wise: one ``send_columns`` call per entity, whatever its length."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from tacdata.view.timeline import SampleTimes

__all__ = ["log_points", "log_series", "log_strip"]


def log_series(
    rec: rr.RecordingStream,
    entity: str,
    values: np.ndarray,
    times: SampleTimes,
    *,
    names: Sequence[str],
    colors: Sequence[tuple[int, int, int]] | None = None,
) -> None:
    """Log an ``(N,)`` or ``(N, K)`` array as ``K`` named line series on one entity."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None]
    n = min(len(values), len(times))
    style = rr.SeriesLines(names=list(names), colors=list(colors) if colors else None)
    rec.log(entity, style, static=True)
    rec.send_columns(entity, indexes=times.head(n).columns(), columns=rr.Scalars.columns(scalars=values[:n]))


def log_points(
    rec: rr.RecordingStream,
    entity: str,
    values: np.ndarray,
    times: SampleTimes,
    *,
    name: str,
    color: tuple[int, int, int],
    marker: str = "cross",
    size: float = 4.0,
) -> None:
    """Log an ``(N,)`` array as one series of markers (no connecting line)."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    style = rr.SeriesPoints(names=name, colors=[color], markers=marker, marker_sizes=size)
    rec.log(entity, style, static=True)
    if len(values) == 0:
        return
    rec.send_columns(entity, indexes=times.columns(), columns=rr.Scalars.columns(scalars=values))


def log_strip(
    rec: rr.RecordingStream,
    root: str,
    labels: Sequence[str],
    times: SampleTimes,
    *,
    colors: dict[str, tuple[int, int, int]],
    order: Sequence[str],
) -> None:
    """Log a categorical state per sample as a coloured strip: one marker series per label.

    Each label gets its own entity ``root/<label>`` (so it has its own colour and legend
    entry), drawn as square markers at a level given by its place in ``order``.
    """
    labels_arr = np.asarray(labels)
    for level, label in enumerate(order):
        at = np.flatnonzero(labels_arr == label)
        if len(at) == 0:
            continue
        sub = SampleTimes(times.frame_index[at], times.time_ns[at])
        value = np.full(len(at), float(len(order) - 1 - level))
        log_points(
            rec, f"{root}/{label}", value, sub, name=label, color=colors[label], marker="square", size=3.0
        )
