"""Ingest and phases on a two-node local Ray cluster give what the local executor gives."""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.executor import LocalExecutor, RayExecutor
from tacdata.ingest import IngestOptions, ingest
from tacdata.ingest.txn import sidecar
from tacdata.phases import run_phases
from tacdata.schema import default_schema
from tests.executor.conftest import assert_same_dataset
from tests.executor.wrappers import DriverCrashError, KillOnce, Probe, Wrapped

pytestmark = pytest.mark.slow

OPTIONS = IngestOptions(workers=2)
#: Episodes of the five-task session these tests ingest (each ingest is most of a test's time).
EPISODES = 3


@pytest.fixture(scope="module")
def session(raw_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three tasks' episodes of the five-task session, in the same folder layout."""
    import shutil

    root = tmp_path_factory.mktemp("ray session")
    for episode in sorted(raw_session.glob("*/*/episode_*"))[:EPISODES]:
        shutil.copytree(episode, root / episode.relative_to(raw_session))
    return root


@pytest.fixture(scope="module")
def local_dataset(session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The session ingested by the local executor."""
    out = tmp_path_factory.mktemp("local") / "dataset"
    ingest([session], schema=default_schema(), out=out, options=OPTIONS)
    return out


def test_cluster_is_two_nodes_on_loopback(ray_cluster: Any) -> None:
    import ray

    nodes = [n for n in ray.nodes() if n["Alive"]]
    assert len(nodes) == 2
    assert {n["NodeManagerAddress"] for n in nodes} == {"127.0.0.1"}


def test_ingest_on_ray_equals_local(
    ray_cluster: Any, session: Path, local_dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "ray dataset"
    result = ingest([session], schema=default_schema(), out=out, options=OPTIONS, executor=RayExecutor())
    assert result.ok and len(result.written) == EPISODES
    assert not sidecar(out, "staging").exists()
    assert_same_dataset(out, local_dataset)
    again = ingest([session], schema=default_schema(), out=out, options=OPTIONS, executor=RayExecutor())
    assert len(again.skipped) == EPISODES and not again.written


def test_ingest_through_local_executor_equals_local_pool(
    session: Path, local_dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "local executor"
    ingest([session], schema=default_schema(), out=out, options=OPTIONS, executor=LocalExecutor(2))
    assert_same_dataset(out, local_dataset)


def test_killed_worker_is_retried_with_identical_result(
    ray_cluster: Any, session: Path, local_dataset: Path, tmp_path: Path
) -> None:
    markers = tmp_path / "markers"
    markers.mkdir()
    ids = sorted(p.relative_to(session).as_posix() for p in session.glob("*/*/episode_*"))
    victims = {ids[0]: "before", ids[2]: "after"}  # dies before staging / once it is on disk
    executor = Wrapped(RayExecutor(max_retries=2), partial(KillOnce, markers=markers, victims=victims))
    out = tmp_path / "killed"
    result = ingest([session], schema=default_schema(), out=out, options=OPTIONS, executor=executor)
    assert sorted(p.name for p in markers.iterdir()) == sorted(v.replace("/", "_") for v in victims)
    assert result.ok and len(result.written) == EPISODES
    assert_same_dataset(out, local_dataset)


def test_worker_that_keeps_dying_fails_with_a_clear_error(ray_cluster: Any, tmp_path: Path) -> None:
    from tacdata.errors import ExecutorError

    with pytest.raises(ExecutorError, match=r"task 0 was lost after 0 retries .*raise --max-retries"):
        list(RayExecutor(max_retries=0).map(_die, [1]))


def _die(item: int) -> int:
    import os
    import signal

    os.kill(os.getpid(), signal.SIGKILL)
    return item


def test_resume_after_driver_crash_redoes_no_staged_episode(
    ray_cluster: Any, session: Path, local_dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "resumed"
    crash = Wrapped(RayExecutor(), crash_after=1)  # one episode committed, then the driver dies
    with pytest.raises(DriverCrashError):
        ingest([session], schema=default_schema(), out=out, options=OPTIONS, executor=crash, commit_every_s=0)
    staging = sidecar(out, "staging")
    # staged before the crash but not committed (a commit frees its episodes' staging)
    staged_before = {p.parent.name for p in staging.glob("*/staged.pkl")}
    assert len(staged_before) <= EPISODES - 1
    log = tmp_path / "log"
    log.mkdir()
    probe = Wrapped(RayExecutor(), partial(Probe, log=log))
    result = ingest([session], schema=default_schema(), out=out, options=OPTIONS, executor=probe)
    assert len(result.skipped) == 1 and len(result.written) == EPISODES - 1
    reran = {p.name: p.read_text() for p in log.iterdir()}
    assert len(reran) == EPISODES - 1
    n_reused = sum(v == "reused" for v in reran.values())
    assert n_reused == len(staged_before), (reran, staged_before)
    assert_same_dataset(out, local_dataset, layout=False)


def test_phases_on_ray_gives_identical_summary(ray_cluster: Any, session: Path, tmp_path: Path) -> None:
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    run_phases([session], local, figures=False, workers=1)
    args = ["phases", str(session), "-o", str(on_ray), "--no-figures", "--executor", "ray"]
    result = CliRunner().invoke(app, [*args, "--address", ray_cluster.address])
    assert result.exit_code == 0, result.output
    assert (on_ray / "summary.json").read_bytes() == (local / "summary.json").read_bytes()
    assert (on_ray / "errors.json").read_text() == (local / "errors.json").read_text()
    import pyarrow.parquet as pq

    for name in ("episodes.parquet", "frames.parquet"):
        assert pq.read_table(on_ray / name).equals(pq.read_table(local / name)), name
