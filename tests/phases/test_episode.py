"""analyse_episode on real folders: lossless hand-built episodes, the synthetic rig, real sensor frames."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from tacdata.errors import SourceError
from tacdata.phases import Phase, PhaseOptions, analyse_episode
from tacdata.schema import default_schema
from tacdata.sources import open_episodes
from tacdata.sources.folder.reader import FolderEpisode
from tests.phases.conftest import LEFT, RIGHT, flat_frames
from tests.phases.test_segment import grasp

SCHEMA = default_schema()
TACTILE = [v.key for v in SCHEMA.tactile_views]


def analyse(path: Path, **kwargs: object):
    opts = kwargs.pop("options", PhaseOptions())
    return analyse_episode(
        FolderEpisode(path), options=opts, gripper=SCHEMA.gripper, tactile_streams=TACTILE, **kwargs
    )


def test_hand_built_episode_gives_exact_values(episode_factory: Callable[..., Path]) -> None:
    width = grasp(30)  # hold (26, 56), 82 frames
    n = len(width)
    rng = np.random.default_rng(1)
    levels_l = rng.integers(0, 256, n)
    levels_r = rng.integers(0, 256, n)
    ep = episode_factory(
        width_mm=width, views={LEFT: flat_frames(levels_l), RIGHT: flat_frames(levels_r)}, gop=20
    )
    a = analyse(ep)
    assert a.frames == n and a.numeric_frames == n and a.fps == 30.0
    assert a.holds == ((26, 56),)
    assert a.task == "press the button"
    expected = (np.abs(np.diff(levels_l)) + np.abs(np.diff(levels_r))) / 2
    np.testing.assert_allclose(a.c_t[1:], expected, rtol=0, atol=1e-12)
    assert a.keyframes == {LEFT: [0, 20, 40, 60, 80], RIGHT: [0, 20, 40, 60, 80]}
    assert np.flatnonzero(a.dropped).tolist() == [1, 20, 21, 40, 41, 60, 61, 80, 81]
    assert a.candidates == n - 1 and a.kept_frames == n - 1 - 9
    np.testing.assert_allclose(a.width_mm, width, atol=1e-9)
    assert (
        a.phase[0] == Phase.APPROACH and a.phase[40] == Phase.SUSTAINED and a.phase[-1] == Phase.POST_CONTACT
    )
    assert a.phase_labels()[26] == "transition"


def test_one_tactile_view_longer_than_the_other(episode_factory: Callable[..., Path]) -> None:
    width = grasp(30)
    n = len(width)
    ep = episode_factory(
        width_mm=width,
        views={LEFT: flat_frames(range(n + 5)), RIGHT: flat_frames([0, 3] * ((n - 4) // 2))},
    )
    a = analyse(ep)
    assert a.view_frames == {LEFT: n + 5, RIGHT: n - 4}
    assert a.frames == n - 4 and len(a.width_mm) == n - 4 and len(a.phase) == n - 4
    np.testing.assert_allclose(a.c_t[1:], (1 + 3) / 2)


def test_lag_5_on_files(episode_factory: Callable[..., Path]) -> None:
    width = grasp(30)
    n = len(width)
    ep = episode_factory(
        width_mm=width, views={LEFT: flat_frames(range(n)), RIGHT: flat_frames(range(n))}, gop=40
    )
    a = analyse(ep, options=PhaseOptions(lag=5))
    assert np.isnan(a.c_t[:5]).all()
    np.testing.assert_allclose(a.c_t[5:], 5.0)
    # keyframes at 0, 40, 80: drops t=5 and t in [40, 45] and [80, 81]
    assert np.flatnonzero(a.dropped).tolist() == [5, 40, 41, 42, 43, 44, 45, 80, 81]


def test_episode_without_hold(episode_factory: Callable[..., Path]) -> None:
    ep = episode_factory(
        width_mm=[60.0] * 40, views={LEFT: flat_frames(range(40)), RIGHT: flat_frames(range(40))}
    )
    a = analyse(ep)
    assert not a.has_holds and set(a.phase_labels()) == {"none"}


def test_missing_gripper_column_and_stream_name_the_fix(episode_factory: Callable[..., Path]) -> None:
    ep = episode_factory(width_mm=[60.0] * 10, views={LEFT: flat_frames(range(10))})
    with pytest.raises(SourceError, match=r"missing stream 'left_wrist_right_tactile'"):
        analyse(ep)
    csv = ep / "observation.state.joint_position" / "data.csv"
    csv.write_text(csv.read_text().replace("gripper", "width"))
    with pytest.raises(SourceError, match=r"gripper column 'gripper' not found \(columns: j1, .*width\)"):
        analyse(ep)


def test_unknown_control_rate_is_an_error(episode_factory: Callable[..., Path]) -> None:
    ep = episode_factory(
        width_mm=[60.0] * 10, views={LEFT: flat_frames(range(10)), RIGHT: flat_frames(range(10))}
    )
    (ep / "metadata.json").write_text(json.dumps({"language_instruction": "x"}))
    with pytest.raises(SourceError, match="control rate unknown: the episode metadata has no positive `fps`"):
        analyse(ep)
    assert analyse(ep, fps=30.0).fps == 30.0


def test_synthetic_sessions_recover_every_ground_truth_hold(raw_session: Path, plug_session: Path) -> None:
    for root in (raw_session, plug_session):
        truth = json.loads((root / "ground_truth.json").read_text())["episodes"]
        readers = list(open_episodes(root))
        assert len(readers) == len(truth)
        for reader in readers:
            a = analyse_episode(
                reader, options=PhaseOptions(), gripper=SCHEMA.gripper, tactile_streams=TACTILE, fps=30.0
            )
            t = truth[reader.episode_id]
            assert [list(h) for h in a.holds] == t["holds"], reader.episode_id
            assert a.frames == t["frames"]
            assert a.keyframes[LEFT][:2] == [0, 120]
            tr = a.c_t[a.kept & (a.phase == Phase.TRANSITION)].mean()
            assert tr > a.c_t[a.kept].mean()


def test_real_sensor_frames_give_the_contact_difference(
    external: Path, episode_factory: Callable[..., Path]
) -> None:
    """Two real 9DTact readouts (no contact, ball pressed): c_t at the switch is their mean difference."""
    folder = external / "9dtact" / "sensor_1" / "depth_calibration"
    ref = cv2.cvtColor(cv2.imread(str(folder / "ref.png")), cv2.COLOR_BGR2RGB)
    sample = cv2.cvtColor(cv2.imread(str(folder / "sample.png")), cv2.COLOR_BGR2RGB)
    seq = [ref] * 5 + [sample] * 5
    ep = episode_factory(width_mm=[60.0] * 10, views={LEFT: seq, RIGHT: seq[::-1]})
    a = analyse(ep)
    expected = np.abs(sample.astype(np.float64) - ref.astype(np.float64)).mean()
    assert expected > 1.0
    assert a.c_t[5] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(np.delete(a.c_t[1:], 4), 0.0)
