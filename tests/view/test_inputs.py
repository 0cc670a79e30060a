"""Inputs beyond tacdata's own: a foreign LeRobot v3.0 dataset, renamed gripper values, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.schema import default_schema, schema_from_dict
from tacdata.view import view
from tacdata.view.plots import GRIPPER_WIDTH, dataset_plots

from .conftest import read_column, scalars

APPLE = Path("rerun/lerobot/v30_apple_storage")


def test_foreign_dataset_with_list_columns_and_no_video(external: Path, tmp_path: Path) -> None:
    root = external / APPLE  # list<float> vectors, names: null, its video left out of the snapshot
    rrd = tmp_path / "apple.rrd"
    (log,) = view(root, [1], save=rrd)
    assert log.videos == [] and any("observation.image: video file" in n for n in log.notes)
    data = pl.read_parquet(root / "data/chunk-000/file-000.parquet").filter(pl.col("episode_index") == 1)
    state = np.stack(data.sort("frame_index")["observation.state"].to_list())
    index, logged = read_column(rrd, "plots/other/observation.state", "Scalars:scalars")
    assert state.shape == (log.frames, 19)
    np.testing.assert_array_equal(index, np.arange(log.frames))
    np.testing.assert_allclose(scalars(logged), state, rtol=1e-6)
    assert "plots/other/action" in log.series


def test_dataset_width_is_the_schemas_gripper_whatever_its_name() -> None:
    doc = default_schema().to_dict()
    for column in doc["features"]["observation.state"]["columns"]:
        if column["column"] == doc["gripper"]["column"]:
            column["name"] = "finger_gap"
    specs = {s.entity: s for s in dataset_plots(schema_from_dict(doc))}
    width = specs[GRIPPER_WIDTH]
    assert (width.source, width.columns) == ("observation.state", ("finger_gap",))
    assert width.scale == 1000.0  # stored in m
    assert "finger_gap" not in specs["plots/joints/observation.state"].columns
    assert specs["plots/gripper/action"].columns == ("finger_gap",)  # the shifted command, in mm


def test_unreadable_or_empty_sources_exit_2_and_leave_no_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    empty = tmp_path / "empty"
    empty.mkdir()
    for source, message in ((bad, "not an MCAP file"), (empty, "no episodes found")):
        out = tmp_path / "out.rrd"
        result = CliRunner().invoke(app, ["view", str(source), "--save", str(out)])
        assert result.exit_code == 2, result.output
        assert message in result.output and str(source) in result.output
        assert not out.exists() and not list(tmp_path.glob(".out.rrd*"))
