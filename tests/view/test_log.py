"""``view`` and ``tacdata view``: episode choice, several episodes in one .rrd, errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import rerun as rr
import rerun.blueprint as rrb
from typer.testing import CliRunner

from tacdata.canvas import CanvasLayout
from tacdata.cli.main import app
from tacdata.errors import SourceError, TacdataError
from tacdata.view import VideoMethod, build_blueprint, view


def test_several_episodes_are_several_recordings_in_one_file(plug_session: Path, tmp_path: Path) -> None:
    out = tmp_path / "two.rrd"
    logs = view(plug_session, [0, 2], save=out, phases=False)
    assert [log.episode.rsplit("/", 1)[1] for log in logs] == ["episode_0000", "episode_0002"]
    archive = rr.dataframe.load_archive(out)
    assert archive.num_recordings() == 2
    ids = sorted(r.recording_id() for r in archive.all_recordings())
    assert ids == sorted(f"{plug_session.name}/{log.episode}" for log in logs)
    assert not list(tmp_path.glob(".two.rrd*")), "temporary parts are removed"


def test_forced_image_method_is_honoured(plug_session: Path, tmp_path: Path) -> None:
    (log,) = view(plug_session, save=tmp_path / "img.rrd", prefer=VideoMethod.IMAGE, phases=False)
    assert {v.method for v in log.videos} == {VideoMethod.IMAGE}
    assert all(v.samples == v.frames_in_file for v in log.videos)


def test_episode_out_of_range(plug_session: Path, tmp_path: Path) -> None:
    with pytest.raises(
        SourceError, match=r"episode 7 does not exist; the session has 3 episodes \(indices 0-2\)"
    ):
        view(plug_session, [7], save=tmp_path / "x.rrd")


def test_missing_source(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="does not exist; check the path"):
        view(tmp_path / "nowhere", save=tmp_path / "x.rrd")


def test_one_sink_only(plug_session: Path, tmp_path: Path) -> None:
    with pytest.raises(TacdataError, match="choose one of save, serve or spawn"):
        view(plug_session, save=tmp_path / "x.rrd", serve=True)


def test_blueprint_crops_canvas_tiles_when_a_dataset_has_no_view_videos() -> None:
    from tacdata.view.episode import EpisodeLog
    from tacdata.view.video import VideoLog

    log = EpisodeLog(episode="e", frames=10, fps=30.0)
    log.videos.append(VideoLog("canvas", VideoMethod.ASSET, "av1", 10, 10))
    log.series += ["plots/gripper/width_mm", "plots/phase/approach"]
    layout = CanvasLayout.tiled(["a", "b"], ["l", "r"])
    blueprint = build_blueprint(log, layout=layout)
    assert isinstance(blueprint, rrb.Blueprint)
    rrb_views = _views(blueprint.root_container)
    names = [v.name for v in rrb_views]
    assert {"a", "b", "l", "r", "canvas"} <= set(names)
    assert "phase (rows top to bottom: approach)" in names


def _views(node: object) -> list:
    if isinstance(node, rrb.View):
        return [node]
    out = []
    for child in getattr(node, "contents", []):
        out += _views(child)
    return out


def test_cli_saves_and_reports(plug_session: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli.rrd"
    result = CliRunner().invoke(
        app, ["view", str(plug_session), "-e", "1", "--save", str(out), "--no-phases"]
    )
    assert result.exit_code == 0, result.output
    assert "episode_0001: " in result.output and "5 videos (stream)" in result.output
    assert rr.dataframe.load_recording(out).recording_id().endswith("episode_0001")


def test_cli_bad_input_exits_2(plug_session: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(
        app, ["view", str(plug_session), "--video", "gif", "--save", str(tmp_path / "x.rrd")]
    )
    assert result.exit_code == 2
    assert "Invalid value for '--video'" in result.output and "'gif' is not one of" in result.output
    result = runner.invoke(app, ["view", str(plug_session), "-e", "9", "--save", str(tmp_path / "x.rrd")])
    assert result.exit_code == 2
    assert "episode 9 does not exist" in result.output
