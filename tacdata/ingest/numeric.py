"""The control clock and the numeric features of one episode, from its tables."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacdata.align import align_frames, check_monotonic, fixed_grid, match_rows
from tacdata.dataset.alignment_report import TableReport
from tacdata.errors import AlignmentError, SourceError
from tacdata.schema import RigSchema, StreamSpec
from tacdata.sources.base import EpisodeReader, StreamKind, Table

__all__ = ["Clock", "NumericEpisode", "read_numeric"]


@dataclass(frozen=True)
class Clock:
    """Control ticks: ``times_ns`` (``None`` when the clock stream has no time column).

    ``grid``: the ticks are not a table's rows (a fixed-rate grid or a camera's frames), so
    every table is matched to them by time.
    """

    n: int
    times_ns: np.ndarray | None
    tolerance_ns: int
    stream: str
    grid: bool = False


@dataclass(frozen=True)
class NumericEpisode:
    """The clock, every numeric feature as ``(T, D)`` float arrays, and per-table reports."""

    clock: Clock
    features: dict[str, np.ndarray]
    reports: dict[str, TableReport]


def read_numeric(reader: EpisodeReader, schema: RigSchema) -> NumericEpisode:
    """Read the tables a schema needs, align them to the clock and build its numeric features.

    Raises:
        SourceError: A table or column is missing, or table row counts disagree.
        AlignmentError: Timestamps go backwards or exceed tolerance.
    """
    episode = reader.episode_id
    needed = {c.stream for f in schema.features.values() for c in f.columns}
    if schema.clock.stream is not None:
        needed.add(schema.clock.stream)
    if schema.clock_kind not in (None, StreamKind.TABLE):
        needed.discard(schema.clock.stream or "")
    tables = {name: _read_table(reader, schema.stream(name)) for name in sorted(needed)}
    try:
        clock = _clock(schema, tables, episode, reader)
    except AlignmentError as exc:  # the clock table's own file, when the clock is a table
        table = tables.get(schema.clock.stream or "")
        raise exc.with_context(file=table.path if table is not None else None) from exc.__cause__
    rows: dict[str, np.ndarray] = {}
    reports: dict[str, TableReport] = {}
    for name, table in tables.items():
        try:
            rows[name], reports[name] = _rows_for_clock(name, table, clock, schema, episode)
        except AlignmentError as exc:  # name the table's file, as every other table error does
            raise exc.with_context(file=table.path) from exc.__cause__
    features: dict[str, np.ndarray] = {}
    for key, spec in schema.features.items():
        if spec.shift is not None:
            continue
        cols = []
        for c in spec.columns:
            table = tables[c.stream]
            if c.column not in table.columns:
                raise SourceError(
                    f"missing column {c.column!r} needed by feature {key} (columns present: "
                    f"{', '.join(table.columns) or 'none'})",
                    episode=episode,
                    stream=table.name,
                    file=table.path,
                )
            cols.append(table.columns[c.column][rows[c.stream]] * c.scale + c.offset)
        features[key] = _as_stored(np.stack(cols, axis=1).astype(spec.dtype))
    for key, spec in schema.features.items():
        if spec.shift is None:
            continue
        base = features[spec.shift.of]
        idx = np.minimum(np.arange(clock.n) + spec.shift.steps, clock.n - 1)
        features[key] = base[idx].astype(spec.dtype)
    return NumericEpisode(clock=clock, features=features, reports=reports)


def _as_stored(values: np.ndarray) -> np.ndarray:
    """``(T, D)`` values as LeRobot stores them: a one-value feature (shape ``(1,)``) is a
    scalar column, so its rows are ``(T,)`` (a ``(T, 1)`` array fails in its writer)."""
    return values[:, 0] if values.shape[1] == 1 else values


def _clock(schema: RigSchema, tables: dict[str, Table], episode: str, reader: EpisodeReader) -> Clock:
    period_ns = 1e9 / schema.fps
    tol_s = schema.alignment.tolerance_s
    tol = round(tol_s * 1e9) if tol_s is not None else round(period_ns / 2)
    if schema.clock.stream is not None and schema.clock_kind is not StreamKind.TABLE:
        return _camera_clock(schema.stream(schema.clock.stream), reader, tol, episode)
    if schema.clock.stream is not None:
        table = tables[schema.clock.stream]
        n = len(table)
        if n == 0:
            raise SourceError("the clock table has no rows (zero-length episode)", episode=episode)
        if table.time_ns is not None:
            check_monotonic(table.time_ns, stream=table.name, episode=episode)
        return Clock(n=n, times_ns=table.time_ns, tolerance_ns=tol, stream=table.name)
    rate = float(schema.clock.rate or schema.fps)
    # the grid spans the time every stream covers: tables and the views' frames alike
    spans = {t.name: t.time_ns for t in tables.values() if t.time_ns is not None and len(t.time_ns)}
    for view in schema.views.values():
        times = reader.frame_times_ns(view.key)
        if times is not None and len(times):
            spans[view.key] = times
    if not spans:
        n = min((len(t) for t in tables.values()), default=0)
        return Clock(n=n, times_ns=None, tolerance_ns=tol, stream=f"grid@{rate:g}Hz")
    start = max(int(t[0]) for t in spans.values())
    end = min(int(t[-1]) for t in spans.values())
    if end < start:
        t0 = min(int(t[0]) for t in spans.values())
        ranges = ", ".join(
            f"{name} {(int(t[0]) - t0) / 1e9:.3f}-{(int(t[-1]) - t0) / 1e9:.3f} s"
            for name, t in spans.items()
        )
        raise AlignmentError(
            f"the streams' time ranges do not overlap ({ranges}), so a {rate:g} Hz clock has no "
            "common span; use one stream as the clock (clock.stream) or record the streams together",
            episode=episode,
        )
    grid = fixed_grid(start, end, rate)
    return Clock(n=len(grid), times_ns=grid, tolerance_ns=tol, stream=f"grid@{rate:g}Hz", grid=True)


def _camera_clock(stream: StreamSpec, reader: EpisodeReader, tol: int, episode: str) -> Clock:
    """Ticks at the frames of a camera stream (a camera-only rig's clock)."""
    times = reader.frame_times_ns(stream.key)
    if times is None:
        info = next((s for s in reader.streams() if s.name == stream.key), None)
        n = info.frames if info is not None and info.frames is not None else 0
    else:
        n = len(times)
        check_monotonic(times, stream=stream.key, episode=episode)
    if n == 0:
        raise SourceError(
            "the clock stream has no frames (zero-length episode)", episode=episode, stream=stream.key
        )
    # tables are sampled at the frame times, as on a fixed grid (``grid``: rows matched by time)
    return Clock(n=n, times_ns=times, tolerance_ns=tol, stream=stream.key, grid=times is not None)


def _rows_for_clock(
    name: str, table: Table, clock: Clock, schema: RigSchema, episode: str
) -> tuple[np.ndarray, TableReport]:
    n = clock.n
    if clock.grid and clock.times_ns is not None and table.time_ns is not None:
        rows = match_rows(
            clock.times_ns, table.time_ns, tolerance_ns=clock.tolerance_ns, stream=table.name, episode=episode
        )
        return rows, TableReport(rows=len(table), method="timestamps")
    by_time = schema.alignment.tables_by_time(schema.source.layout) and name != schema.clock.stream
    if by_time and clock.times_ns is not None and table.time_ns is not None and len(table):
        # topics at their own rates (a 10 Hz gripper on a 30 Hz joint clock): each row to its
        # nearest tick within tolerance, a tick without one holds the previous row, as frames do
        matched = align_frames(
            clock.times_ns,
            table.time_ns,
            n_ticks=n,
            n_frames=len(table),
            tolerance_ns=clock.tolerance_ns,
            max_hold=schema.alignment.max_hold,
            stream=table.name,
            episode=episode,
            unit="row",
        )
        worst_ms = round(matched.max_offset_ms, 3)
        report = TableReport(rows=len(table), method="timestamps", max_offset_ms=worst_ms, held=matched.held)
        return matched.source_index, report
    if len(table) != n:
        raise SourceError(
            f"row counts disagree: {table.name} has {len(table)} rows but the clock stream "
            f"{clock.stream} has {n}; every table needs one row per control tick",
            episode=episode,
            stream=table.name,
            file=table.path,
        )
    offset_ms = None
    if table.time_ns is not None and clock.times_ns is not None:
        check_monotonic(table.time_ns, stream=table.name, episode=episode)
        off = np.abs(table.time_ns - clock.times_ns)
        worst = int(np.argmax(off))
        if off[worst] > clock.tolerance_ns:
            raise AlignmentError(
                f"row {worst + 1} is {off[worst] / 1e6:.1f} ms from the clock's row (tolerance "
                f"{clock.tolerance_ns / 1e6:.1f} ms); the tables' timestamps exceed tolerance",
                episode=episode,
                stream=table.name,
                time_s=(int(clock.times_ns[worst]) - int(clock.times_ns[0])) / 1e9,
            )
        offset_ms = round(float(off[worst]) / 1e6, 3)
    return np.arange(n), TableReport(rows=len(table), method="index", max_offset_ms=offset_ms)


def _read_table(reader: EpisodeReader, stream: StreamSpec) -> Table:
    """Read a table stream, keeping only the schema's message ``field`` when it names one."""
    if stream.msg_field is None:
        return reader.read_table(stream.key)
    try:
        return reader.read_table(stream.key, field=stream.msg_field)  # type: ignore[call-arg]
    except TypeError:
        raise SourceError(
            f"stream {stream.name!r} names field {stream.msg_field!r}, but this source has no message "
            "fields (folder CSVs are addressed by column); remove `field` from the schema",
            episode=reader.episode_id,
            stream=stream.key,
        ) from None
