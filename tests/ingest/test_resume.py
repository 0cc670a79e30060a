"""``kill -9`` at any moment leaves a loadable dataset; the rerun completes it to the same content."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from tacdata.dataset import TacdataDataset, check_dataset
from tacdata.ingest import IngestResult, ingest
from tacdata.ingest.txn import Transaction, sidecar
from tacdata.schema import default_schema
from tests.conftest import REPO
from tests.ingest.conftest import FULL

_SCRIPT = """
import sys
from pathlib import Path
from tacdata.ingest import ingest
from tacdata.schema import default_schema
from tests.ingest.conftest import FULL

if __name__ == "__main__":
    src, out = Path(sys.argv[1]), Path(sys.argv[2])
    ingest([src], schema=default_schema(), out=out, options=FULL, commit_every_s=0)
"""


def _rows(root: Path) -> dict[str, np.ndarray]:
    tables = [pq.read_table(p).to_pandas() for p in sorted((root / "data").glob("*/*.parquet"))]
    import pandas as pd

    df = pd.concat(tables).sort_values("index")
    return {c: np.stack(df[c].to_numpy()) for c in df.columns}


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset("t/t", root=root, video_backend="pyav")


@pytest.mark.slow
def test_kill_9_then_rerun_matches_uninterrupted(
    plug_session: Path, full_dataset: tuple[Path, IngestResult], tmp_path: Path
) -> None:
    reference, _ = full_dataset
    out = tmp_path / "killed dataset"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-c", _SCRIPT, str(plug_session), str(out)],
        cwd=REPO,
        env=env,
        start_new_session=True,
    )
    deadline = time.monotonic() + 300
    try:
        while not (out / "meta" / "info.json").exists():  # the first commit swapped the dataset in
            assert proc.poll() is None, "ingest ended before it could be killed"
            assert time.monotonic() < deadline, "no commit within 300 s"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the run and its worker processes
        proc.wait()
    # at the moment of the kill: a dataset that loads, with whole episodes only
    n = _load(out).num_episodes
    assert 1 <= n < 3
    report = check_dataset(out, load=False)
    assert report.ok, report.to_text()

    result = ingest([plug_session], schema=default_schema(), out=out, options=FULL)
    assert len(result.skipped) == n and len(result.written) == 3 - n
    for what in ("txn", "old", "staging"):
        assert not sidecar(out, what).exists(), what
    ours, theirs = _rows(out), _rows(reference)
    assert ours.keys() == theirs.keys()
    for key in ours:
        np.testing.assert_array_equal(ours[key], theirs[key], err_msg=key)
    a, b = (TacdataDataset.open(r) for r in (out, reference))
    pa, pb = ([d.provenance(e) for e in d.episodes] for d in (a, b))
    assert None not in pa and None not in pb
    assert [p.source_hash for p in pa] == [p.source_hash for p in pb]  # type: ignore[union-attr]
    assert [p.alignment for p in pa] == [p.alignment for p in pb]  # type: ignore[union-attr]
    ds, ref = _load(out), _load(reference)
    assert len(ds) == len(ref)
    for i in (0, len(ds) // 2, len(ds) - 1):
        for key in ("observation.images.canvas", "observation.images.left_wrist_left_tactile"):
            diff = (ds[i][key] - ref[i][key]).abs().mean().item()
            assert diff < 2 / 255, (i, key, diff)


def test_swap_interrupted_between_renames_is_recovered(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    out.mkdir()
    (out / "v").write_text("old")
    old = sidecar(out, "old")
    out.replace(old)  # crash right after the first of the fallback's two renames
    Transaction.recover(out)
    assert (out / "v").read_text() == "old" and not old.exists()


def test_commit_swaps_atomically_and_keeps_hard_linked_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "ds"
    (out / "data" / "chunk-000").mkdir(parents=True)
    (out / "meta").mkdir()
    (out / "data" / "chunk-000" / "file-000.parquet").write_text("rows")
    (out / "meta" / "info.json").write_text("v1")
    for exchange_works in (True, False):
        if not exchange_works:
            monkeypatch.setattr("tacdata.ingest.txn.exchange", lambda a, b: False)
        txn = Transaction(out)
        work = txn.begin()
        linked = work / "data" / "chunk-000" / "file-000.parquet"
        assert linked.stat().st_ino == (out / "data" / "chunk-000" / "file-000.parquet").stat().st_ino
        (work / "meta" / "info.json").write_text("v2")  # copied, so the live one is untouched
        before = (out / "meta" / "info.json").read_text()
        txn.commit()
        assert (out / "meta" / "info.json").read_text() == "v2"
        assert before == "v1"
        assert not work.exists() and not sidecar(out, "old").exists()
        (out / "meta" / "info.json").write_text("v1")


def test_a_staging_left_by_an_older_tacdata_is_staged_again(tmp_path: Path) -> None:
    """Resume reuses complete stagings; one pickled with the untyped records of an older
    version (provenance files and alignment as dicts) is not reused but staged again."""
    from dataclasses import replace

    from tacdata.dataset import AlignmentReport, SourceFile
    from tacdata.ingest.episode import StagedEpisode

    current = StagedEpisode(
        source_id="s/episode_0000",
        source_root=str(tmp_path),
        source_hash="ab" * 32,
        files=[SourceFile(path="a.csv", size=3, sha256="cd" * 32)],
        task="plug",
        length=0,
        features={},
        videos={},
        alignment=AlignmentReport(),
        warnings=[],
        folder=tmp_path,
    )
    current.save()
    assert StagedEpisode.load(tmp_path) == current
    older = replace(current, files=[{"path": "a.csv", "size": 3, "sha256": "cd" * 32}], alignment={})  # type: ignore[arg-type]
    older.save()
    assert StagedEpisode.load(tmp_path) is None
