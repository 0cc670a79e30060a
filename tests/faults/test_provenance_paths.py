"""Recorded provenance is data: ``view`` never walks a ``source_root`` a hostile dataset names."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tacdata.dataset.format import PROVENANCE_COLUMN


@pytest.mark.timeout(120)
def test_view_ignores_a_source_root_of_slash(dataset_copy: Path, tmp_path: Path) -> None:
    from tacdata.view import view

    for path in sorted((dataset_copy / "meta" / "episodes").rglob("*.parquet")):
        table = pq.read_table(path)
        docs = [json.loads(v) for v in table.column(PROVENANCE_COLUMN).to_pylist()]
        for doc in docs:
            doc["source_root"] = "/"
        column = pa.array([json.dumps(d) for d in docs], type=table.schema.field(PROVENANCE_COLUMN).type)
        table = table.set_column(table.schema.get_field_index(PROVENANCE_COLUMN), PROVENANCE_COLUMN, column)
        pq.write_table(table, path)
    run = view(dataset_copy, episodes=[0], save=tmp_path / "ep0.rrd", phases=True)
    notes = " ".join(n for log in run for n in log.notes)
    assert "raw source of this episode is not available" in notes
    assert (tmp_path / "ep0.rrd").is_file()
