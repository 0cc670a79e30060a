"""``tacdata train`` commands."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from tacdata.cli.main import app

runner = CliRunner()


def test_train_geometry(train_dataset: Path) -> None:
    result = runner.invoke(app, ["train", "geometry", str(train_dataset)])
    assert result.exit_code == 0, result.output
    assert "4 latent frames x 8x20 tokens (32x32 px each) = 640; tactile columns from 16" in result.output
    assert "left_wrist_left_tactile: 16 tokens per latent frame" in result.output


def test_train_stats_and_sample(train_dataset: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["train", "stats", str(train_dataset), "--cache-dir", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "horizon 48, relative dims [0, 1, 2, 3, 4, 5, 6]" in result.output
    assert len(list(tmp_path.glob("norm_stats-*.json"))) == 1
    result = runner.invoke(app, ["train", "sample", str(train_dataset), "--stage", "2", "--upstream"])
    assert result.exit_code == 0, result.output
    assert "tactile_now: (4, 2, 3, 256, 256) torch.float32" in result.output


def test_train_errors(train_dataset: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["train", "stats", str(train_dataset), "--horizon", "40"])
    assert result.exit_code == 2 and "action_horizon=40 must equal" in result.output
    result = runner.invoke(app, ["train", "geometry", str(tmp_path)])
    assert result.exit_code == 2 and "not a LeRobot dataset" in result.output
    result = runner.invoke(app, ["train", "sample", str(train_dataset), "--index", "100000"])
    assert result.exit_code == 2 and "out of range" in result.output
