"""The local executor, executor selection, and the CLI's --executor/--address usage errors."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.errors import ExecutorError
from tacdata.executor import LocalExecutor, RayExecutor, make_executor

runner = CliRunner()


def _square_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


@pytest.mark.parametrize("workers", [1, 2])
def test_local_executor_keeps_input_order(workers: int) -> None:
    with LocalExecutor(workers) as executor:
        got = list(executor.map(_square_pid, list(range(9))))
    assert [v for v, _ in got] == [x * x for x in range(9)]
    pids = {pid for _, pid in got}
    assert (pids == {os.getpid()}) == (workers == 1)


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError(f"item {x} is bad")
    return x


def test_this_process_works_beside_the_pool_and_errors_propagate() -> None:
    got = list(LocalExecutor(2).map(_square_pid, list(range(12))))
    pids = {pid for _, pid in got}
    assert os.getpid() in pids and len(pids) == 2  # the caller and one pool process
    for workers in (2, 3):
        with pytest.raises(ValueError, match="item 3 is bad"):
            list(LocalExecutor(workers).map(_fail_on_three, list(range(8))))


def test_closing_early_stops_the_map() -> None:
    it = LocalExecutor(2).map(_square_pid, list(range(50)))
    assert next(it)[0] == 0
    it.close()  # cancels what has not started; no hang


def test_make_executor_names_and_errors() -> None:
    assert isinstance(make_executor("local", workers=1), LocalExecutor)
    assert isinstance(make_executor("ray", address="auto"), RayExecutor)
    with pytest.raises(ExecutorError, match="unknown executor 'spark'; choose one of local, ray"):
        make_executor("spark")
    with pytest.raises(ExecutorError, match="--address is for --executor ray"):
        make_executor("local", address="10.0.0.1:6379")
    with pytest.raises(ExecutorError, match="max_in_flight must be at least 1 task, got 0"):
        RayExecutor(max_in_flight=0)


@pytest.mark.parametrize("command", ["ingest", "phases"])
def test_cli_rejects_unknown_executor_and_stray_address(command: str, tmp_path: Path) -> None:
    base = [command, str(tmp_path), "--out", str(tmp_path / "o")]
    result = runner.invoke(app, [*base, "--executor", "spark"])
    assert result.exit_code == 2 and "unknown executor 'spark'" in result.output
    result = runner.invoke(app, [*base, "--address", "10.0.0.1:6379"])
    assert result.exit_code == 2 and "--address is for --executor ray" in result.output
