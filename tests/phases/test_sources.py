"""The same session as folders, MCAP files and ROS bags gives the same Q2 summary."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest

from tacdata.phases import run_phases
from tacdata.synth.export_mcap import export_mcap
from tacdata.synth.export_rosbag import export_rosbag

SCHEMAS = Path(__file__).resolve().parents[2] / "schemas"
EXPORTS: dict[str, tuple[Callable[[Path, Path], object], str]] = {
    "mcap": (lambda s, o: export_mcap(s, o), "flexiv_intac_mcap.yaml"),
    "ros1": (lambda s, o: export_rosbag(s, o, ros_version=1), "flexiv_intac_rosbag.yaml"),
}


@pytest.fixture(scope="module")
def folder_summary(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("q2_folder")
    run_phases([plug_session], out, figures=False)
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("kind", sorted(EXPORTS))
def test_message_sources_match_the_folder_session(
    kind: str, plug_session: Path, folder_summary: dict, tmp_path: Path
) -> None:
    export, schema = EXPORTS[kind]
    export(plug_session, tmp_path / kind)
    out = tmp_path / "q2"
    run_phases([tmp_path / kind], out, schema=SCHEMAS / schema, workers=2, figures=False)
    assert json.loads((out / "errors.json").read_text()) == []
    assert json.loads((out / "summary.json").read_text()) == folder_summary
    assert folder_summary["episodes"] == 3
