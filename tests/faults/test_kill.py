"""``kill -9`` at named stages: no process of the killed run survives, a rerun gives the same data."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from tacdata.dataset.reader import TacdataDataset
from tacdata.ingest import ingest
from tacdata.ingest.txn import sidecar
from tacdata.lock import lock_path
from tacdata.schema import default_schema
from tests.faults.conftest import TINY_DATASET, TINY_DATASET_ARGS, Held, session_processes


def content(root: Path) -> dict[str, object]:
    """What a dataset and its rerun must share: rows, episodes, totals, statistics."""
    data = pq.read_table(sorted((root / "data").rglob("*.parquet"))).to_pydict()
    dataset = TacdataDataset.open(root)
    provenance = [dataset.provenance(ep) for ep in dataset.episodes]
    info = json.loads((root / "meta" / "info.json").read_text())
    return {
        "rows": data,
        "episodes": [(p.source_id, p.source_hash) for p in provenance if p is not None],
        "total": (info["total_episodes"], info["total_frames"]),
        "stats": json.loads((root / "meta" / "stats.json").read_text()),
    }


def _flat(stats: dict[str, dict[str, list[float]]]) -> dict[str, np.ndarray]:
    return {f"{k}/{s}": np.asarray(v, dtype=np.float64) for k, d in stats.items() for s, v in d.items()}


def _resume_equals(raw: Path, out: Path, reference: Path) -> None:
    ingest([raw], schema=default_schema(), out=out, options=TINY_DATASET)
    got, want = content(out), content(reference)
    got_stats, want_stats = _flat(got.pop("stats")), _flat(want.pop("stats"))  # type: ignore[arg-type]
    assert got == want
    assert got_stats.keys() == want_stats.keys()
    for key, value in want_stats.items():  # float32 columns aggregated per commit: equal up to rounding
        np.testing.assert_allclose(got_stats[key], value, rtol=1e-6, atol=1e-9, err_msg=key)
    for what in ("staging", "txn", "old"):
        assert not sidecar(out, what).exists(), what
    assert not lock_path(out).exists()


def test_kill9_of_multiworker_ingest_leaves_no_process(
    tiny_raw: Path, tiny_dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    run = Held(
        ["ingest", tiny_raw, "--out", out, "--tactile-video", "copy", "--workers", 3],
        {"ingest.stage": "hold"},
        tmp_path / "f",
    )
    run.wait_reached("ingest.stage", count=2)
    assert len(session_processes(run.proc.pid)) >= 3  # the command, its forkserver and workers
    run.kill()
    deadline = time.monotonic() + 5
    while session_processes(run.proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = session_processes(run.proc.pid)
    for pid in left:  # never leave them to the next test, but fail
        os.kill(pid, signal.SIGKILL)
    assert left == []
    _resume_equals(tiny_raw, out, tiny_dataset)


def test_kill9_at_each_stage_then_resume_is_equal(tiny_raw: Path, tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    # one run killed per stage, each resuming the last; commits every episode so every stage recurs
    for point in ("ingest.appended", "ingest.commit", "ingest.committed"):
        args = ["ingest", tiny_raw, "--out", out, *TINY_DATASET_ARGS, "--commit-every", 0]
        killed = Held(args, {point: "kill"}, tmp_path / point).finish()
        assert killed.code == -signal.SIGKILL, killed
        if (out / "meta" / "info.json").exists():  # never a half-visible episode
            dataset = TacdataDataset.open(out)
            assert dataset.missing_provenance() == []
            assert (
                len(dataset.episodes)
                == json.loads((out / "meta" / "info.json").read_text())["total_episodes"]
            )
    _resume_equals(tiny_raw, out, tiny_dataset)
