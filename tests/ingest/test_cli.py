"""``tacdata ingest`` exit codes and reports (the happy path is covered through the API)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from typer.testing import CliRunner

from tacdata.cli.main import app

runner = CliRunner()


def test_bad_episode_exit_codes_and_report(episode_copy: Path, tmp_path: Path) -> None:
    shutil.rmtree(episode_copy / "observation.image.third_view")
    out = tmp_path / "ds"
    stopped = runner.invoke(app, ["ingest", str(episode_copy), "--out", str(out), "--workers", "1"])
    assert stopped.exit_code == 2
    assert "missing stream 'third_view'" in stopped.output
    report = tmp_path / "errors.json"
    args = ["ingest", str(episode_copy), "-o", str(out), "--keep-going", "--error-report", str(report)]
    kept = runner.invoke(app, args)
    assert kept.exit_code == 1
    assert "1 episode(s) failed" in kept.output
    assert json.loads(report.read_text())["failed"][0]["stream"] == "third_view"
    assert not out.exists()


def test_usage_errors(tmp_path: Path) -> None:
    result = runner.invoke(
        app, ["ingest", str(tmp_path), "-o", str(tmp_path / "o"), "--tactile-video", "zip"]
    )
    assert result.exit_code == 2 and "'zip' is not one of" in result.output
    result = runner.invoke(
        app, ["ingest", str(tmp_path / "none"), "-o", str(tmp_path / "o"), "-s", "nope.yaml"]
    )
    assert result.exit_code == 2 and "schema file nope.yaml does not exist" in result.output
