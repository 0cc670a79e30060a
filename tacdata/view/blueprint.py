"""The default screen: cameras and tactile sensors on top, the episode's trace below.

The trace column pairs the gripper width with tactile activity ``c_t`` and the phase strip,
the way the paper's trace figure does; joints, end effector and other values sit in tabs
beside it, with the task and metadata documents.

Plot time axes: rerun 0.26's ``TimeAxis(link="LinkToGlobal")`` opens every linked plot on a
zero-width range when the blueprint arrives before the data (rerun issue #11168), so each
plot keeps an independent axis and states its visible range instead: the whole episode by
default, or a window around the time cursor (``plot_window``). Every plot then opens on the
same span, so the phase strip lines up with the curves above it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import rerun.blueprint as rrb

from tacdata.canvas import CanvasLayout, TileKind
from tacdata.view.episode import (
    CANVAS,
    EPISODE_METADATA,
    EPISODE_PHASE_LOG,
    EPISODE_TASK,
    PLOTS,
    TACTILE,
    VISUAL,
    EpisodeLog,
)
from tacdata.view.timeline import FRAME_INDEX, TIMESTAMP

__all__ = ["TRACE_GROUPS", "build_blueprint", "plot_views"]

#: Plot groups of the trace column, top to bottom, and their titles.
TRACE_GROUPS = ("gripper", "tactile", "phase")
_TITLES = {
    "gripper": "gripper width (mm)",
    "joints": "joints",
    "eef": "end effector",
    "tactile": "tactile activity c_t",
    "phase": "phase",
    "other": "other",
}
_TRACE_SHARES = {"gripper": 1.2, "tactile": 1.0, "phase": 0.8}
#: Plot data heights in pixels on a 1600x1000 window (measured in the real viewer), to size
#: the legend's band: the three trace plots together, and one plot of the side tabs.
_TRACE_PX = 440.0
_SIDE_PX = 380.0
#: One legend row in pixels (egui's default body font) and its frame.
_LEGEND_ROW_PX = 23.0
_LEGEND_PAD_PX = 14.0


def build_blueprint(
    log: EpisodeLog, *, layout: CanvasLayout | None = None, plot_window: float | None = None
) -> rrb.Blueprint:
    """The default blueprint for one logged episode.

    Args:
        log: What was logged (entity paths of videos and series, their value ranges).
        layout: The canvas layout of a dataset; when the dataset stores no per-view videos,
            its tiles are shown as views cropped from the canvas.
        plot_window: Seconds of plot shown around the time cursor; ``None`` shows the whole
            episode.
    """
    top = _views_row(log, layout)
    trace, side_plots = plot_views(log, plot_window=plot_window)
    documents = rrb.Tabs(
        rrb.TextDocumentView(origin=EPISODE_TASK, name="task"),
        rrb.TextDocumentView(origin=EPISODE_METADATA, name="metadata"),
        rrb.TextLogView(origin=EPISODE_PHASE_LOG, name="phase log"),
        name="episode",
    )
    side: rrb.Container = (
        rrb.Vertical(rrb.Tabs(*side_plots, name="robot"), documents, row_shares=[3, 1])
        if side_plots
        else rrb.Vertical(documents)
    )
    if trace:
        shares = [_TRACE_SHARES.get(_group(v), 1.0) for v in trace]
        column = rrb.Vertical(*trace, row_shares=shares, name="trace")
        bottom: rrb.Container = rrb.Horizontal(column, side, column_shares=[3, 2])
    else:
        bottom = side
    return rrb.Blueprint(
        rrb.Vertical(top, bottom, row_shares=[2, 3]),
        rrb.TimePanel(state="collapsed", timeline=TIMESTAMP),
        collapse_panels=True,
    )


def plot_views(
    log: EpisodeLog, *, plot_window: float | None = None
) -> tuple[list[rrb.TimeSeriesView], list[rrb.TimeSeriesView]]:
    """``(trace column, side tabs)``: one view per trace group, one per other plotted entity."""
    ranges = _time_ranges(log, plot_window)
    trace = []
    side = []
    groups = log.plot_groups()
    shares = {g: _TRACE_SHARES[g] for g in groups if g in TRACE_GROUPS}
    for group in groups:
        if group == "phase":  # too many rows for a legend beside the strip: the title names them
            title = f"phase (rows top to bottom: {', '.join(_strip_labels(log))})"
            trace.append(_plot_view(log, f"{PLOTS}/phase", title, ranges, 0.0, legend=False))
            continue
        if group in TRACE_GROUPS:
            height = _TRACE_PX * shares[group] / sum(shares.values())
            trace.append(_plot_view(log, f"{PLOTS}/{group}", _TITLES[group], ranges, height))
            continue
        for entity in log.series:
            if entity.startswith(f"{PLOTS}/{group}/"):
                name = f"{_TITLES.get(group, group)}: {entity.split('/', 2)[2]}"
                side.append(_plot_view(log, entity, name, ranges, _SIDE_PX))
    return trace, side


def _strip_labels(log: EpisodeLog) -> list[str]:
    """The phase labels logged, in the strip's order (its rows, top to bottom)."""
    from tacdata.view.phases import PHASE_ORDER, PHASE_STRIP

    paths = [*log.extents, *log.series]
    logged = {p.removeprefix(PHASE_STRIP + "/") for p in paths if p.startswith(PHASE_STRIP + "/")}
    return [label for label in PHASE_ORDER if label in logged]


def _group(view: rrb.TimeSeriesView) -> str:
    return str(view.origin).strip("/").split("/")[1]


def _plot_view(
    log: EpisodeLog,
    origin: str,
    name: str,
    ranges: list[rrb.VisibleTimeRange],
    height_px: float,
    *,
    legend: bool = True,
) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        axis_x=rrb.archetypes.TimeAxis(link="Independent"),
        axis_y=_value_axis(log, origin, height_px if legend else None),
        plot_legend=rrb.PlotLegend(corner="RightTop", visible=legend),
        time_ranges=ranges,
    )


def _value_axis(log: EpisodeLog, origin: str, height_px: float | None) -> rrb.ScalarAxis | None:
    """A y range with a free band at the top for the legend (``height_px``), so it covers no data."""
    inside = [e for path, e in log.extents.items() if path == origin or path.startswith(origin + "/")]
    finite = [e for e in inside if math.isfinite(e.lo) and math.isfinite(e.hi)]
    if not finite:
        return None
    lo = min(e.lo for e in finite)
    hi = max(e.hi for e in finite)
    rows = sum(e.names for e in inside)
    span = hi - lo if hi > lo else max(1.0, abs(hi))
    margin = 0.06 if height_px is not None else 0.12  # a strip's square markers need more room
    lo, hi = lo - margin * span, hi + margin * span
    band = 0.0 if height_px is None else min(0.6, (rows * _LEGEND_ROW_PX + _LEGEND_PAD_PX) / height_px)
    hi += (hi - lo) * band / (1.0 - band)
    return rrb.ScalarAxis(range=(lo, hi))


def _time_ranges(log: EpisodeLog, plot_window: float | None) -> list[rrb.VisibleTimeRange]:
    """The span every plot shows, on both timelines: the episode, or a window at the cursor."""
    if plot_window is not None:
        half = plot_window / 2.0
        steps = max(1, round(half * log.fps))
        return [
            rrb.VisibleTimeRange(
                TIMESTAMP,
                start=rrb.TimeRangeBoundary.cursor_relative(seconds=-half),
                end=rrb.TimeRangeBoundary.cursor_relative(seconds=half),
            ),
            rrb.VisibleTimeRange(
                FRAME_INDEX,
                start=rrb.TimeRangeBoundary.cursor_relative(seq=-steps),
                end=rrb.TimeRangeBoundary.cursor_relative(seq=steps),
            ),
        ]
    if log.clock is not None and len(log.clock) > 0:
        first_step, last_step = int(log.clock.frame_index[0]), int(log.clock.frame_index[-1])
        first_ns, last_ns = int(log.clock.time_ns[0]), int(log.clock.time_ns[-1])
    else:
        first_step, last_step = 0, max(0, log.frames - 1)
        first_ns, last_ns = 0, round(last_step * 1e9 / log.fps)
    return [
        rrb.VisibleTimeRange(
            TIMESTAMP,
            start=rrb.TimeRangeBoundary.absolute(nanos=first_ns),
            end=rrb.TimeRangeBoundary.absolute(nanos=last_ns),
        ),
        rrb.VisibleTimeRange(
            FRAME_INDEX,
            start=rrb.TimeRangeBoundary.absolute(seq=first_step),
            end=rrb.TimeRangeBoundary.absolute(seq=last_step),
        ),
    ]


def _views_row(log: EpisodeLog, layout: CanvasLayout | None) -> rrb.Container:
    visual = [_image_view(e) for e in log.video_entities(VISUAL)]
    tactile = [_image_view(e) for e in log.video_entities(TACTILE)]
    has_canvas = bool(log.video_entities(CANVAS))
    if has_canvas and layout is not None and not (visual or tactile):
        visual = [_tile_view(layout, t.name) for t in layout.of_kind(TileKind.VISUAL)]
        tactile = [_tile_view(layout, t.name) for t in layout.of_kind(TileKind.TACTILE)]
    row: list[rrb.Container | rrb.View] = list(visual)
    if tactile:
        row.append(rrb.Vertical(*tactile, name="tactile"))
    shares: Sequence[float] = [1.0] * len(visual) + ([0.5] if tactile else [])
    views = rrb.Horizontal(*row, column_shares=list(shares), name="views") if row else None
    if has_canvas:
        canvas = rrb.Spatial2DView(origin=CANVAS, name="canvas")
        return rrb.Tabs(views, canvas, name="video") if views is not None else rrb.Horizontal(canvas)
    return views if views is not None else rrb.Horizontal()


def _image_view(entity: str) -> rrb.Spatial2DView:
    return rrb.Spatial2DView(origin=entity, name=entity.split("/", 1)[-1])


def _tile_view(layout: CanvasLayout, name: str) -> rrb.Spatial2DView:
    t = layout.tile(name)
    return rrb.Spatial2DView(
        origin=CANVAS,
        name=t.name,
        visual_bounds=rrb.VisualBounds2D(x_range=(t.x, t.x + t.w), y_range=(t.y, t.y + t.h)),
    )
