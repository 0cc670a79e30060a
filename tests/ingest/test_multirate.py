"""Topics at their own rates meet a table clock by timestamps (MCAP and bags); folder rigs keep
one row per tick, and ``alignment.tables`` chooses either way."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from tacdata.dataset import TacdataDataset
from tacdata.errors import AlignmentError, SourceError
from tacdata.ingest import ingest
from tacdata.schema import schema_from_dict
from tests.sources.test_custom_types import T0, _header, _store, _write

PERIOD = 33_333_333  # 30 Hz joint states: the clock


def _recording(path: Path, *, gap_after: int | None = None) -> Path:
    """Joint states at 30 Hz; a gripper width (std_msgs/Float64, no header: log time) at 10 Hz,
    a tenth of a period late; ``gap_after``: the gripper goes silent for 0.3 s after that row."""
    store = _store()
    joints = store.types["sensor_msgs/msg/JointState"]
    width = store.types["std_msgs/msg/Float64"]
    n = 60
    ticks = T0 + np.arange(n, dtype=np.int64) * PERIOD
    states = [
        (
            int(t),
            joints(
                header=_header(store, int(t)),
                name=["j1"],
                position=np.array([i * 0.01]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            ),
        )
        for i, t in enumerate(ticks)
    ]
    grip_times = [int(t) + PERIOD // 10 for t in ticks[::3]]
    if gap_after is not None:
        grip_times = [t for i, t in enumerate(grip_times) if not gap_after < i <= gap_after + 3]
    grips = [(t, width(data=0.08 - 0.001 * ((t - T0) // PERIOD))) for t in grip_times]
    _write(
        path,
        store,
        {
            "/joint_states": ("sensor_msgs/msg/JointState", states),
            "/gripper": ("std_msgs/msg/Float64", grips),
        },
    )
    return path


def _schema(**alignment: Any) -> Any:
    return schema_from_dict(
        {
            "name": "multirate",
            "robot_type": "test",
            "fps": 30,
            "source": {"layout": "mcap"},
            "task": {"fixed": "hold"},
            "clock": {"stream": "joints"},
            "alignment": alignment,
            "streams": {
                "joints": {"kind": "table", "key": "/joint_states"},
                "gripper": {"kind": "table", "key": "/gripper", "time_source": "log"},
            },
            "features": {
                "observation.state": {
                    "stream": "joints",
                    "columns": [{"column": "position/j1", "name": "j1"}],
                },
                "observation.gripper": {
                    "stream": "gripper",
                    "columns": [{"column": "data", "name": "width"}],
                },
            },
        }
    )


def test_a_slower_topic_is_matched_by_time_and_held(tmp_path: Path) -> None:
    path = _recording(tmp_path / "rig.mcap")
    result = ingest([path], schema=_schema(), out=tmp_path / "ds", workers=1)
    assert result.ok, result.failed
    table = pq.read_table(tmp_path / "ds" / "data" / "chunk-000" / "file-000.parquet")
    width = np.asarray(table.column("observation.gripper").to_pylist()).reshape(-1)
    assert len(width) == 60
    # tick i holds the width recorded at tick 3 * (i // 3): the nearest row, then held twice
    expected = 0.08 - 0.001 * (3 * (np.arange(60) // 3))
    np.testing.assert_allclose(width, expected, atol=1e-9)
    dataset = TacdataDataset.open(tmp_path / "ds")
    prov = dataset.provenance(dataset.episodes[0])
    assert prov is not None
    gripper = prov.alignment.tables["gripper"]
    assert (gripper.method, gripper.rows, gripper.held) == ("timestamps", 20, 40)
    assert gripper.max_offset_ms is not None and gripper.max_offset_ms == pytest.approx(
        PERIOD / 10 / 1e6, abs=0.01
    )


def test_a_longer_silence_than_max_hold_is_refused_and_index_mode_keeps_the_old_rule(tmp_path: Path) -> None:
    path = _recording(tmp_path / "gap.mcap", gap_after=5)
    with pytest.raises(
        AlignmentError, match=r"stream /gripper.*consecutive control ticks have no row within .* dropped rows"
    ):
        ingest([path], schema=_schema(), out=tmp_path / "a", workers=1)
    assert ingest([path], schema=_schema(max_hold=12), out=tmp_path / "b", workers=1).ok
    with pytest.raises(SourceError, match=r"row counts disagree: /gripper has \d+ rows but the clock stream"):
        ingest([path], schema=_schema(tables="index"), out=tmp_path / "c", workers=1)
