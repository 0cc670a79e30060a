"""``tacdata check`` finds NaN in the data, edited statistics, an edited tile and a missing task list."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tacdata.dataset import check_dataset


def _errors(root: Path) -> str:
    report = check_dataset(root, decode=False, load=False)
    return "\n".join(
        f"{f.check} {f.feature} {f.file} {f.message}" for f in report.findings if f.level == "error"
    )


def test_check_finds_what_used_to_pass(dataset_copy: Path) -> None:
    assert _errors(dataset_copy) == ""  # the recomputed statistics agree with the stored ones
    data = sorted((dataset_copy / "data").rglob("*.parquet"))[0]
    table = pq.read_table(data)
    state = np.asarray(table.column("observation.state").to_pylist(), dtype=np.float32)
    state[5, 2] = np.nan
    column = pa.array(list(state), type=table.schema.field("observation.state").type)
    pq.write_table(
        table.set_column(table.schema.get_field_index("observation.state"), "observation.state", column), data
    )
    stats_path = dataset_copy / "meta" / "stats.json"
    stats = json.loads(stats_path.read_text())
    stats["action"]["mean"][0] += 0.01
    stats_path.write_text(json.dumps(stats))
    info_path = dataset_copy / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    canvas = info["features"]["observation.images.canvas"]["tacdata"]["layout"]
    canvas["tiles"][0]["w"] += 40
    info_path.write_text(json.dumps(info))
    errors = _errors(dataset_copy)
    assert "values observation.state None 1 NaN or infinite values (first at global row 5)" in errors
    assert "stats action None mean in stats.json does not match the data (dimension 0" in errors
    assert "canvas layout missing or invalid" in errors and "overlaps another tile" in errors
    (dataset_copy / "meta" / "tasks.parquet").unlink()
    assert "meta/tasks.parquet is missing" in _errors(dataset_copy)  # named before anything loads
    (dataset_copy / "meta" / "tasks.parquet").write_bytes(b"")
    assert "meta/tasks.parquet is not a readable parquet file" in _errors(dataset_copy)
