"""The default screen: trace column, stated time ranges, legends kept off the data, c_t colour."""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from tacdata.view.blueprint import plot_views

from .conftest import Logged, read_static

INDEPENDENT = 1  # rerun.blueprint.components.LinkAxis.Independent


def _ranges(view: rrb.TimeSeriesView) -> dict[str, tuple[int, int]]:
    rows = view.properties["VisibleTimeRanges"].ranges.as_arrow_array().to_pylist()
    return {r["timeline"]: (r["range"]["start"], r["range"]["end"]) for r in rows}


def test_every_plot_states_the_episode_and_leaves_its_legend_a_band(raw_rrd: Logged) -> None:
    log = raw_rrd.log
    assert log.clock is not None
    trace, side = plot_views(log)
    assert [str(v.origin) for v in trace] == ["plots/gripper", "plots/tactile", "plots/phase"]
    assert trace[2].name == "phase (rows top to bottom: approach, transition, sustained, post_contact)"
    assert [str(v.origin) for v in side] == [
        "plots/joints/observation.state",
        "plots/eef/observation.state.eef_pose",
        "plots/eef/actions.eef_pose",
    ]
    episode = {
        "timestamp": (int(log.clock.time_ns[0]), int(log.clock.time_ns[-1])),
        "frame_index": (0, log.frames - 1),
    }
    for view in trace + side:
        origin = str(view.origin)
        assert view.properties["TimeAxis"].link.as_arrow_array().to_pylist() == [INDEPENDENT], origin
        assert _ranges(view) == episode, origin
        ((lo, hi),) = view.properties["ScalarAxis"].range.as_arrow_array().to_pylist()
        inside = [e for p, e in log.extents.items() if p == origin or p.startswith(origin + "/")]
        data_lo = min(e.lo for e in inside if np.isfinite(e.lo))
        data_hi = max(e.hi for e in inside if np.isfinite(e.hi))
        assert lo < data_lo and data_hi < hi, origin
        legend = view.properties["PlotLegend"].visible.as_arrow_array().to_pylist() == [True]
        assert legend == (origin != "plots/phase"), origin
        if legend:
            assert (hi - data_hi) / (hi - lo) > 0.1, f"{origin}: no free band for its legend"


def test_plot_window_follows_the_cursor(raw_rrd: Logged) -> None:
    trace, _ = plot_views(raw_rrd.log, plot_window=4.0)
    assert _ranges(trace[0]) == {"timestamp": (-2_000_000_000, 2_000_000_000), "frame_index": (-60, 60)}


def test_c_t_is_light_on_the_dark_plot(raw_rrd: Logged) -> None:
    (packed,) = read_static(raw_rrd.rrd, "plots/tactile/c_t", "SeriesLines:colors").to_pylist()[0]
    rgb = [(packed >> shift) & 0xFF for shift in (24, 16, 8)]
    assert min(rgb) > 180, f"c_t drawn in {rgb}"
