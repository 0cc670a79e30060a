"""Property-style: randomly damaged copies of a raw session and of a dataset, fed to every command.

A fixed seed and a bounded number of cases. For every case: no traceback and no internal
error, an exit code of 0/1/2 as documented, and for ingest ``--keep-going`` nothing partial
(every episode in the dataset has its provenance) and every undamaged episode present.
"""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.dataset.reader import TacdataDataset
from tests.faults.conftest import TINY_DATASET_ARGS

SEED = 16
runner = CliRunner()


def damage(folder: Path, rng: random.Random) -> str:
    """Damage one random file under ``folder``; returns what was done."""
    files = sorted(p for p in folder.rglob("*") if p.is_file() and not p.is_symlink())
    target = rng.choice(files)
    data = target.read_bytes()
    how = rng.choice(["truncate", "flip", "delete", "edit"])
    if how == "delete":
        target.unlink()
    elif how == "truncate":
        target.write_bytes(data[: rng.randrange(max(1, len(data)))])
    elif how == "flip" and data:
        buf = bytearray(data)
        for _ in range(8):
            buf[rng.randrange(len(buf))] ^= 0xFF
        target.write_bytes(bytes(buf))
    else:
        target.write_bytes(_edited(data, rng))
    return f"{how} {target.relative_to(folder)}"


def _edited(data: bytes, rng: random.Random) -> bytes:
    """Metadata edited by hand: a JSON value or a CSV cell replaced by something wrong."""
    text = data.decode("utf-8", errors="replace")
    bad = rng.choice(["NaN", "-1", '"x"', "1e400", "null", "[]"])
    try:
        doc = json.loads(text)
    except ValueError:
        lines = text.splitlines()
        if len(lines) > 2:
            i = rng.randrange(1, len(lines))
            cells = lines[i].split(",")
            cells[rng.randrange(len(cells))] = bad.strip('"')
            lines[i] = ",".join(cells)
        return ("\n".join(lines) + "\n").encode()
    if isinstance(doc, dict) and doc:
        key = rng.choice(sorted(doc))
        doc[key] = json.loads(bad) if bad not in ("NaN", "1e400") else float(bad.replace("1e400", "inf"))
    return json.dumps(doc).encode()


def _run(args: list[object]) -> tuple[int, str]:
    result = runner.invoke(app, [str(a) for a in args])
    output = result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{args}: {result.exception!r}\n{output}"
    )
    assert "Traceback" not in output and "internal error" not in output, output
    assert result.exit_code in (0, 1, 2), f"{args}: exit {result.exit_code}\n{output}"
    return result.exit_code, output


@pytest.mark.parametrize("case", range(3))
def test_damaged_raw_session(case: int, tiny_raw: Path, tmp_path: Path) -> None:
    rng = random.Random(SEED * 100 + case)
    root = tmp_path / "raw"
    shutil.copytree(tiny_raw, root)
    episodes = sorted(p.relative_to(root).as_posix() for p in root.glob("*/*/episode_*"))
    victim = rng.choice(episodes)
    what = damage(root / victim, rng)
    out = tmp_path / "out"
    code, output = _run(["ingest", root, "--out", out, "--keep-going", *TINY_DATASET_ARGS])
    dataset = TacdataDataset.open(out)
    assert dataset.missing_provenance() == [], what  # nothing partial
    present = {p.source_id for ep in dataset.episodes if (p := dataset.provenance(ep)) is not None}
    assert set(episodes) - {victim} <= present, (what, output)  # every good episode is in
    assert (code == 0) == (victim in present), (what, output)
    _run(["phases", root, "--out", tmp_path / "q2", "--no-figures"])


@pytest.mark.parametrize("case", range(4))
def test_damaged_dataset(case: int, tiny_dataset: Path, tmp_path: Path) -> None:
    rng = random.Random(SEED * 1000 + case)
    root = tmp_path / "dataset"
    shutil.copytree(tiny_dataset, root)
    what = damage(root, rng)
    code, output = _run(["check", root])
    assert code in (1, 2), (what, output)  # damage is found, never "OK"
    _run(["view", root, "--episode", 0, "--save", tmp_path / "ep0.rrd"])
