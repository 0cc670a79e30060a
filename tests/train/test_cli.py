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


def test_train_prompts_and_foreign_dataset_options(
    train_dataset: Path, foreign_dataset: Path, tmp_path: Path
) -> None:
    import json

    result = runner.invoke(app, ["train", "prompts", str(train_dataset)])
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.output.splitlines()]
    assert rows and rows[0]["task_index"] == 0 and rows[0]["task"].startswith("Pick up the plug")
    result = runner.invoke(app, ["train", "prompts", str(train_dataset), "--text-cache", str(tmp_path)])
    assert result.exit_code == 1 and "missing in" in result.output
    # a dataset LeRobot wrote: statistics need no canvas, samples compose one from the cameras
    result = runner.invoke(app, ["train", "stats", str(foreign_dataset), "--cache-dir", str(tmp_path)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["train", "stats", str(foreign_dataset), "--state-key", "observation.joints"])
    assert result.exit_code == 2 and "--state-key/--action-key" in result.output
    (tmp_path / "ex.json").write_text("[1]")
    args = [
        "train",
        "sample",
        str(foreign_dataset),
        "--upstream",
        "--exclude-list",
        str(tmp_path / "ex.json"),
    ]
    for key in ("cam_high", "cam_wrist"):
        args += ["--visual-key", f"observation.images.{key}"]
    for key in ("finger_tactile_left", "finger_tactile_right"):
        args += ["--tactile-key", f"observation.images.{key}"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "40 samples" in result.output  # episode 1 excluded
    assert (
        "image: [(3, 13, 256, 256), (3, 13, 256, 256), (3, 13, 256, 256), (3, 13, 256, 256)]" in result.output
    )
