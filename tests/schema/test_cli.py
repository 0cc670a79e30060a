"""``tacdata schema``: check, export, show."""

from __future__ import annotations

import json
from pathlib import Path

import yaml
from typer.testing import CliRunner

from tacdata.cli.main import app

runner = CliRunner()
REPO = Path(__file__).resolve().parents[2]


def test_schema_check_ok_and_bad(tmp_path: Path) -> None:
    ok = runner.invoke(app, ["schema", "check", str(REPO / "schemas" / "flexiv_intac.yaml")])
    assert ok.exit_code == 0, ok.output
    assert "ok (flexiv_intac, 8 streams, 4 features, canvas 256x640 with 4 tiles)" in ok.output
    doc = yaml.safe_load((REPO / "schemas" / "flexiv_intac.yaml").read_text())
    doc["views"]["third_view"]["kind"] = "thermal"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(doc, sort_keys=False))
    result = runner.invoke(app, ["schema", "check", str(bad)])
    assert result.exit_code == 1
    assert "views.third_view.kind: expected one of visual, tactile, found str 'thermal'" in result.output


def test_schema_export_and_show(tmp_path: Path) -> None:
    out = tmp_path / "rig.schema.json"
    assert runner.invoke(app, ["schema", "export", "-o", str(out)]).exit_code == 0
    schema = json.loads(out.read_text())
    assert schema["title"] == "tacdata rig schema" and "streams" in schema["required"]
    shown = runner.invoke(app, ["schema", "show"])
    assert shown.exit_code == 0 and yaml.safe_load(shown.output)["name"] == "flexiv_intac"
    assert runner.invoke(app, ["schema", "show", "nope"]).exit_code == 2


def test_schema_list_names_every_shipped_schema_and_each_loads_by_name() -> None:
    from tacdata.schema import load_schema

    listed = runner.invoke(app, ["schema", "list"])
    assert listed.exit_code == 0, listed.output
    names = [line.split()[0] for line in listed.output.splitlines()]
    assert {"flexiv_intac", "rerun_rosbag2", "realsense_bag", "joint_state_bag"} <= set(names)
    for name in names:
        assert load_schema(name).name == name
        shown = runner.invoke(app, ["schema", "show", name])
        assert shown.exit_code == 0 and yaml.safe_load(shown.output)["name"] == name
    missing = runner.invoke(app, ["schema", "show", "nope"])
    assert "shipped: flexiv_intac" in missing.output and "rerun_rosbag2" in missing.output
