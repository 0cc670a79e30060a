"""Disk full, SIGTERM and SIGINT during a multi-worker ingest: a clean stop, then a resume to equal data.

One chain over one output, each run resuming the last: a run out of room (``ulimit -f``,
unprivileged: Python ignores SIGXFSZ, so writes fail with EFBIG), a run stopped by SIGINT at
the whole process group (Ctrl-C) while its workers stage, a run stopped by SIGTERM after its
first commit, and a last run that must give the data of an uninterrupted one.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

from tacdata.dataset.reader import TacdataDataset
from tacdata.lock import lock_path
from tests.faults.conftest import TINY_DATASET_ARGS, Held, cli_env, session_processes
from tests.faults.test_kill import _resume_equals

#: Largest file size of the out-of-room run: below one episode's staged statistics sample.
FILE_LIMIT = 700_000


def _no_process_left(sid: int) -> None:
    deadline = time.monotonic() + 5
    while session_processes(sid) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = session_processes(sid)
    for pid in left:  # never leave them to the next test, but fail
        os.kill(pid, signal.SIGKILL)
    assert left == []


def _episodes(out: Path) -> int:
    if not (out / "meta" / "info.json").exists():
        return 0
    dataset = TacdataDataset.open(out)
    assert dataset.missing_provenance() == []  # never a half-visible episode
    total = json.loads((out / "meta" / "info.json").read_text())["total_episodes"]
    assert len(dataset.episodes) == total
    return total


def _stopped(run: Held, signum: int, code: int) -> None:
    done = run.finish(timeout=60)
    assert done.code == code, done
    lines = done.err.strip().splitlines()
    assert lines[-1].startswith(f"stopped by {signal.Signals(signum).name} before the end, cleanly"), done
    assert "Traceback" not in done.err, done
    _no_process_left(run.proc.pid)


def test_disk_full_sigterm_sigint_then_resume(tiny_raw: Path, tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = ["ingest", tiny_raw, "--out", out, *TINY_DATASET_ARGS[:2], "--commit-every", 0]

    def limit_file_size() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT, FILE_LIMIT))

    full = subprocess.run(
        [sys.executable, "-m", "tacdata.cli.main", *map(str, args), "--workers", "2", "--keep-going"],
        capture_output=True,
        text=True,
        env=cli_env(),
        preexec_fn=limit_file_size,
        timeout=240,
        check=False,
    )
    assert full.returncode == 2, full
    (line,) = full.stderr.strip().splitlines()
    assert line.startswith("error: episode 2025-01-15/operator_a/episode_000"), line
    assert "out of storage space (" in line and "the disk is full, or a quota or file size limit" in line
    assert line.endswith("free space and rerun the same command to resume")
    assert _episodes(out) == 0 and not lock_path(out).exists()

    # SIGINT (Ctrl-C) to the whole process group while both workers stage
    sigint = Held([*args, "--workers", 2], {"ingest.stage": "hold"}, tmp_path / "int")
    sigint.wait_reached("ingest.stage", count=2)
    os.killpg(sigint.proc.pid, signal.SIGINT)
    _stopped(sigint, signal.SIGINT, 130)
    assert _episodes(out) == 0 and not lock_path(out).exists()

    # SIGTERM (kill, a scheduler) to the command alone, its first episode committed
    term = Held([*args, "--workers", 3], {"ingest.appended": "hold"}, tmp_path / "term")
    term.wait_reached("ingest.appended")
    os.kill(term.proc.pid, signal.SIGTERM)
    _stopped(term, signal.SIGTERM, 143)
    assert _episodes(out) == 1 and not lock_path(out).exists()

    _resume_equals(tiny_raw, out, tiny_dataset)
