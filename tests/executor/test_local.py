"""The local executor, executor selection, and the CLI's --executor/--address usage errors."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.errors import DecodeError, ErrorContext, ExecutorError
from tacdata.executor import LocalExecutor, RayExecutor, make_executor
from tacdata.executor.local import RUN_AHEAD_THREAD
from tacdata.executor.progress import report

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


def _reporting(x: int) -> int:
    for k in range(3):
        report((x, k, os.getpid()))
    if x == 5:
        raise DecodeError("bad packet", episode=f"ep{x}", stream="left_tactile", file="v.mp4", time_s=0.5)
    return x


@pytest.mark.parametrize(
    ("workers", "run_ahead"), [(1, False), (1, True), (2, False), (2, True)], ids=lambda v: str(v)
)
def test_progress_reaches_the_calling_thread_and_errors_arrive_whole(workers: int, run_ahead: bool) -> None:
    """Every mode: in this thread, beside a pool, ahead in a thread, ahead in a pool."""
    import threading

    heard: list[tuple[tuple[int, int, int], str]] = []
    executor = LocalExecutor(workers, run_ahead=run_ahead)

    def hear(event: tuple[int, int, int]) -> None:
        heard.append((event, threading.current_thread().name))

    assert list(executor.map(_reporting, [0, 1, 2, 3], on_progress=hear)) == [0, 1, 2, 3]
    assert sorted(e[:2] for e, _ in heard) == [(x, k) for x in range(4) for k in range(3)]
    assert {name for _, name in heard} == {threading.current_thread().name}
    assert ({pid for (_, _, pid), _ in heard} == {os.getpid()}) == (workers == 1)
    with pytest.raises(DecodeError) as raised:
        list(executor.map(_reporting, [4, 5, 6, 7, 8]))
    assert raised.value.where == ErrorContext("ep5", "v.mp4", "left_tactile", 0.5)
    assert str(raised.value) == "episode ep5, stream left_tactile, file v.mp4, t=0.500s: bad packet"
    assert not any(t.name == RUN_AHEAD_THREAD for t in threading.enumerate())


def _slow_reporting(x: int) -> int:
    import time

    for _ in range(200 if x else 1):  # item 0 at once, the others 2 s each
        report(x)
        time.sleep(0.01)
    return x


def test_run_ahead_thread_abandons_its_task_when_the_caller_stops() -> None:
    import threading
    import time

    it = LocalExecutor(1, run_ahead=True).map(_slow_reporting, [0, 1, 2])
    assert next(it) == 0  # item 1 now runs ahead in the thread (2 s if left alone)
    started = time.monotonic()
    it.close()
    assert time.monotonic() - started < 1.0
    assert not any(t.name == RUN_AHEAD_THREAD for t in threading.enumerate())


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


def test_the_executor_sits_below_ingest_and_phases() -> None:
    """Importing the executors loads neither domain (no import cycle through a task module)."""
    import subprocess
    import sys

    code = (
        "import sys, tacdata.executor, tacdata.executor.progress; "
        "print(sorted(m for m in sys.modules if m.startswith(('tacdata.ingest', 'tacdata.phases'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
