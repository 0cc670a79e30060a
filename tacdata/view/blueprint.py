"""The default screen: cameras on top, tactile sensors beside them, plots below.

Every plot links its time axis to the global one, so the phase strip at the bottom lines up
with the gripper width, joints and tactile activity above it.
"""

from __future__ import annotations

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

__all__ = ["build_blueprint"]

_PLOT_TITLES = {
    "gripper": "gripper width (mm)",
    "joints": "joints (rad)",
    "eef": "end effector",
    "tactile": "tactile activity c_t",
    "phase": "phase",
}
_PLOT_SHARES = {"phase": 0.6}


def build_blueprint(log: EpisodeLog, *, layout: CanvasLayout | None = None) -> rrb.Blueprint:
    """The default blueprint for one logged episode.

    Args:
        log: What was logged (entity paths of videos and series).
        layout: The canvas layout of a dataset; when the dataset stores no per-view videos,
            its tiles are shown as views cropped from the canvas.
    """
    top = _views_row(log, layout)
    plots = _plots_column(log)
    side = rrb.Vertical(
        rrb.TextDocumentView(origin=EPISODE_TASK, name="task"),
        rrb.Tabs(
            rrb.TextDocumentView(origin=EPISODE_METADATA, name="metadata"),
            rrb.TextLogView(origin=EPISODE_PHASE_LOG, name="phases"),
        ),
        row_shares=[1, 4],
    )
    bottom = rrb.Horizontal(plots, side, column_shares=[4, 1]) if plots else side
    return rrb.Blueprint(
        rrb.Vertical(top, bottom, row_shares=[1, 1]),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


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
    shares = [1.0] * len(visual) + ([0.5] if tactile else [])
    views = rrb.Horizontal(*row, column_shares=shares, name="views") if row else None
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


def _plots_column(log: EpisodeLog) -> rrb.Container | None:
    groups = log.plot_groups()
    if not groups:
        return None
    views = [_plot_view(g) for g in groups]
    shares: Sequence[float] = [_PLOT_SHARES.get(g, 1.0) for g in groups]
    return rrb.Vertical(*views, row_shares=list(shares), name="plots")


def _plot_view(group: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        origin=f"{PLOTS}/{group}",
        name=_PLOT_TITLES.get(group, group),
        axis_x=rrb.archetypes.TimeAxis(link="LinkToGlobal"),
        plot_legend=rrb.PlotLegend(visible=True),
    )
