"""Hand-computed cases of the diagnostic's rules beyond the paper's core: stream length
tolerance, measured control rate, episodes shorter than the lag, intra-only streams, the
summary's counts and the figures' labels."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tacdata.phases import PhaseOptions, analyse_episode, episode_contrast, summarise
from tacdata.phases.contrasts import PhaseSummary, Summary
from tacdata.phases.episode import measured_rate_hz
from tacdata.phases.figures import phase_figure
from tacdata.phases.options import ControlRate
from tacdata.phases.run import expected_drop_fraction, run_phases
from tacdata.schema import default_schema
from tacdata.sources.folder.reader import FolderEpisode
from tests.phases.conftest import LEFT, RIGHT, flat_frames
from tests.phases.test_segment import grasp, trace

SCHEMA = default_schema()
TACTILE = [v.key for v in SCHEMA.tactile_views]


def _analyse(path: Path, options: PhaseOptions | None = None):  # type: ignore[no-untyped-def]
    return analyse_episode(
        FolderEpisode(path),
        options=options or PhaseOptions(),
        gripper=SCHEMA.gripper,
        tactile_streams=TACTILE,
        fps=30.0,
        task="t",
    )


@pytest.mark.parametrize(("extra", "warned"), [(30, False), (31, True)])
def test_length_mismatch_warns_just_past_one_second(
    episode_factory: Callable[..., Path], extra: int, warned: bool
) -> None:
    width = grasp(30)  # 82 frames
    n = len(width)
    views = {LEFT: flat_frames(range(n)), RIGHT: flat_frames(range(n))}
    ep = episode_factory(width_mm=np.concatenate([width, np.full(extra, 80.0)]), views=views)
    c = episode_contrast(_analyse(ep))
    assert c.frames == n and c.length_mismatch_frames == extra  # truncated to the shortest
    assert c.length_mismatch is warned  # 30 frames at 30 Hz is exactly the 1 s tolerance
    assert bool(c.warnings()) is warned
    if warned:
        assert f"differ by {extra} frames (1.03 s); analysed on the shortest ({n} frames)" in c.warnings()[0]
    assert summarise([c], lag=1).episodes_length_mismatch == int(warned)


@pytest.mark.parametrize(
    ("recorded", "choice", "used", "mismatch"),
    [
        (30, ControlRate.AUTO, 30.0, False),
        (15, ControlRate.AUTO, 15.0, True),  # the timestamps win when they disagree by > 5%
        (15, ControlRate.SCHEMA, 30.0, True),  # still warned about
        (29, ControlRate.AUTO, 30.0, False),  # within 5%: the schema's rate
        (29, ControlRate.MEASURED, 29.0, False),
    ],
)
def test_control_rate_from_the_recorded_timestamps(
    episode_factory: Callable[..., Path], recorded: int, choice: ControlRate, used: float, mismatch: bool
) -> None:
    width = grasp(30)
    n = len(width)
    ep = episode_factory(
        width_mm=width,
        views={LEFT: flat_frames(range(n)), RIGHT: flat_frames(range(n))},
        recorded_fps=recorded,
    )
    a = _analyse(ep, PhaseOptions(control_rate=choice))
    assert a.measured_fps == pytest.approx(recorded, rel=1e-3)
    assert a.fps == pytest.approx(used, rel=1e-3) and a.schema_fps == 30.0
    c = episode_contrast(a)
    assert c.rate_mismatch is mismatch
    if mismatch:
        assert "timestamps say 15.00 Hz but the schema says 30 Hz" in c.warnings()[-1]
    assert measured_rate_hz(np.array([0, 10, 20])) == pytest.approx(1e8)
    assert measured_rate_hz(None) is None and measured_rate_hz(np.array([5])) is None


def test_speed_threshold_follows_the_rate_it_is_measured_at(episode_factory: Callable[..., Path]) -> None:
    """0.5 mm per frame is 15 mm/s at 30 Hz (a movement) but 7.5 mm/s at 15 Hz (none)."""
    width = trace(("flat", 80, 20), ("ramp", 20, 120), ("flat", 20, 30), ("ramp", 80, 120), ("flat", 80, 20))
    n = len(width)
    views = {LEFT: flat_frames(np.arange(n) % 200), RIGHT: flat_frames(np.arange(n) % 200)}
    ep = episode_factory(width_mm=width, views=views, recorded_fps=15)
    assert _analyse(ep, PhaseOptions(control_rate=ControlRate.SCHEMA)).holds  # read as 30 Hz: a hold
    assert _analyse(ep).holds == ()  # at the recorded 15 Hz the fingers never move fast enough


def test_episodes_shorter_than_the_lag_are_counted_apart(episode_factory: Callable[..., Path]) -> None:
    ep = episode_factory(
        width_mm=[80.0] * 4, views={LEFT: flat_frames([1, 2, 3, 4]), RIGHT: flat_frames([1] * 4)}
    )
    c = episode_contrast(_analyse(ep, PhaseOptions(lag=5)))
    assert c.too_short and not c.analysed
    s = summarise([c], lag=5)
    assert (s.episodes, s.episodes_without_hold, s.episodes_too_short) == (0, 0, 1)
    c1 = episode_contrast(_analyse(ep, PhaseOptions(lag=1)))
    s1 = summarise([c1], lag=1)
    assert (s1.episodes_without_hold, s1.episodes_too_short) == (1, 0)


def test_intra_only_streams_drop_nothing_and_say_so(
    episode_factory: Callable[..., Path], tmp_path: Path
) -> None:
    width = grasp(30)
    n = len(width)
    views = {LEFT: flat_frames(range(n)), RIGHT: flat_frames(range(n))}
    ep = episode_factory(width_mm=width, views=views, gop=1)  # every frame a keyframe
    a = _analyse(ep)
    assert a.intra_only == tuple(TACTILE) and a.dropped_frames == 0 and a.kept_frames == n - 1
    warnings: list[str] = []
    summary = run_phases([ep.parent], tmp_path / "q2", figures=False, warn=warnings.append)
    assert summary.keyframe_dropped_fraction == 0.0 and summary.frames == n - 1
    assert summary.intra_only_views == tuple(TACTILE)
    assert any("every frame a keyframe" in w and "nothing was dropped" in w for w in warnings)
    assert "none for the intra-only views" in (tmp_path / "q2" / "report.md").read_text()


def test_expected_keyframe_drops_at_each_lag() -> None:
    assert expected_drop_fraction(120, 1) == pytest.approx(2 / 120)
    assert expected_drop_fraction(120, 5) == pytest.approx(6 / 120)
    assert expected_drop_fraction(2, 1) == 1.0


def _summary(episodes: int, se: float | None) -> Summary:
    phase = PhaseSummary(
        ratio_mean=1.0 if episodes else None,
        ratio_se=se,
        frame_share_mean=0.2 if episodes else None,
        change_share_mean=0.2 if episodes else None,
        episodes=episodes,
    )
    names = ("approach", "transition", "sustained", "post_contact", "between")
    return Summary(
        lag=1,
        episodes=episodes,
        episodes_without_hold=0 if episodes else 3,
        frames=100 * episodes,
        keyframe_dropped_fraction=0.0,
        phases=dict.fromkeys(names, phase),
        transition_gt_sustained_fraction=None,
        transition_gt_approach_fraction=None,
        per_task={},
    )


def test_figure_labels_bars_counts_and_empty_runs() -> None:
    from matplotlib.container import ErrorbarContainer

    fig = phase_figure(_summary(1, None))  # one episode: SE undefined
    ax_a, ax_b = fig.axes
    assert not any(isinstance(c, ErrorbarContainer) for c in ax_a.containers)  # no zero-height bars
    assert "no SE bar" in ax_a.get_xlabel() and "one episode" in ax_a.get_xlabel()
    assert "not one of the paper's phases" in ax_a.get_xlabel()
    assert ax_b.get_title(loc="left") == "(b) proportion of frames and of change"
    assert {t.get_text() for t in ax_b.get_legend().get_texts()} == {
        "share of frames",
        "share of change (sum of $c_t$)",
    }
    assert sum(t.get_text() == "n=1" for t in ax_a.texts) == 5
    fig = phase_figure(_summary(4, 0.1))
    assert any(isinstance(c, ErrorbarContainer) for c in fig.axes[0].containers)
    assert fig.axes[0].get_legend().get_texts()[0].get_text() == "± SE over episodes"
    empty = phase_figure(_summary(0, None))
    assert len(empty.axes) == 1 and "No episode had a hold" in empty.axes[0].texts[0].get_text()
