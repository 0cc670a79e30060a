"""The audit on sessions with known answers: injected delays, a frozen and a dead view, a
clean session; its files; the exclusion list LeRobot's own edit tool takes."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import polars as pl
import pytest

from tests.audit.conftest import DEAD, FROZEN

VIEWS = ("left_wrist_left_tactile", "left_wrist_right_tactile")


def _rows(out: Path) -> list[dict]:
    return pl.read_parquet(out / "audit.parquet").to_dicts()


def _truth(session: Path) -> dict:
    return json.loads((session / "ground_truth.json").read_text())["episodes"]


def test_delay_estimates_follow_the_injected_delays(faulty_audit: Path, faulty_session: Path) -> None:
    truth = _truth(faulty_session)
    offsets = []
    for row in _rows(faulty_audit):
        t = truth[row["episode"]]
        assert row["holds"] >= 1
        broken = {f["view"] for f in t["tactile_faults"]}
        estimates = [row[f"{v}.delay_frames"] for v in VIEWS if v not in broken]
        injected = t["tactile_delay_frames"][VIEWS[0]]
        if not estimates or any(e is None for e in estimates):
            offsets.append(None)
            continue
        offsets.append(statistics.mean(estimates) - injected)
    known = [o for o in offsets if o is not None]
    constant = statistics.median(known)
    within = [o is not None and abs(o - constant) <= 1 for o in offsets]
    assert sum(within) >= 0.9 * len(offsets), offsets


def test_exactly_the_outlying_delays_are_flagged(faulty_audit: Path, faulty_session: Path) -> None:
    truth = _truth(faulty_session)
    rows = _rows(faulty_audit)
    injected = [truth[r["episode"]]["tactile_delay_frames"][VIEWS[0]] for r in rows]
    median = statistics.median(injected)
    assert median == 4.5
    outlying = [abs(d - median) > 3 for d in injected]
    assert [r["flag.delay_outlier"] for r in rows] == outlying
    # both views of an episode are delayed alike: no view disagrees where both respond
    fine = [r for r in rows if not r["flag.frozen_view"] and not r["flag.dead_view"]]
    assert not any(r["flag.views_disagree"] for r in fine)


def test_frozen_and_dead_views_are_flagged(faulty_audit: Path) -> None:
    rows = _rows(faulty_audit)
    frozen = [i for i, r in enumerate(rows) if r[f"{FROZEN[0]}.frozen"]]
    dead = [(i, v) for i, r in enumerate(rows) for v in VIEWS if r[f"{v}.dead"]]
    assert frozen[:1] == [FROZEN[1]] and rows[FROZEN[1]][f"{FROZEN[0]}.longest_repeat_s"] > 1.0
    assert dead == [(DEAD[1], DEAD[0])]
    assert rows[DEAD[1]][f"{DEAD[0]}.delay_frames"] is None
    assert not any(r[f"{VIEWS[1]}.frozen"] for i, r in enumerate(rows) if i != DEAD[1])


def test_audit_files_and_report(faulty_audit: Path) -> None:
    data = json.loads((faulty_audit / "audit.json").read_text())
    rows = _rows(faulty_audit)
    assert data["episodes"] == len(rows) == 10
    flagged = [r["episode_index"] for r in rows if r["flagged"]]
    assert data["exclude"] == flagged == json.loads((faulty_audit / "exclude.json").read_text())
    assert data["exclude_indices"] == "position in this run"
    assert data["flags"]["dead_view"] == 1 and data["flags"]["frozen_view"] >= 1
    for row in rows:  # the streams measured from the recorded timestamps and files
        assert row["gripper.rate_hz"] == pytest.approx(30, rel=0.01)
        for v in VIEWS:
            assert row[f"{v}.rate_hz"] == pytest.approx(30, rel=0.01)
            assert row[f"{v}.dropped_frames"] == 0
            assert 10 < row[f"{v}.bitrate_kbps"] < 400
    report = (faulty_audit / "report.md").read_text()
    assert "## Audit" in report and f"{data['flagged']} flagged" in report
    assert "dead view left_wrist_right_tactile" in report


def test_nothing_is_flagged_on_a_clean_session(raw_session: Path, tmp_path: Path) -> None:
    from tacdata.audit import run_audit

    result = run_audit([raw_session], tmp_path, figures=False, workers=2)
    assert result["episodes"] == 5
    assert result["flagged"] == 0, result["flagged_episodes"]
    assert json.loads((tmp_path / "exclude.json").read_text()) == []


def test_cli_writes_the_exclusion_list_and_exits_1(
    faulty_session: Path, faulty_audit: Path, tmp_path: Path
) -> None:
    from typer.testing import CliRunner

    from tacdata.cli.main import app

    exclude = tmp_path / "lists" / "bad.json"
    out = tmp_path / "audit"
    args = ["audit", str(faulty_session), "--out", str(out), "--exclude-list", str(exclude)]
    result = CliRunner().invoke(app, [*args, "--no-figures", "--workers", "2", "--lag", "1,5"])
    assert result.exit_code == 1, result.output  # episodes were flagged
    assert "10 episodes analysed (0 without a hold, 0 failed)" in result.output
    expected = json.loads((faulty_audit / "exclude.json").read_text())
    assert json.loads(exclude.read_text()) == expected and expected
    assert f"audit: {len(expected)} of 10 episodes flagged" in result.output
    assert "frozen view left_wrist_left_tactile" in result.output
    # the same single decode gives both lags and the audit
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["by_lag"]) == ["1", "5"]
    run = json.loads((out / "run.json").read_text())
    assert run["audit"]["delay_threshold_frames"] == 3.0 and run["options"]["lags"] == [1, 5]
