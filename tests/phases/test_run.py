"""run_phases end to end: every output, and summary numbers equal to a straightforward reference."""

from __future__ import annotations

import itertools
import json
import math
import shutil
import statistics
from pathlib import Path

import av
import numpy as np
import polars as pl
import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.phases import PhaseOptions, Summary, run_phases
from tacdata.phases.plan import (
    EpisodeJob,
    PhaseRig,
    SamplingRule,
    sampling_counts,
    select_per_task,
    stride_indices,
)
from tacdata.schema import default_schema
from tacdata.sources.folder.reader import FolderEpisode

SUMMARY_KEYS = [
    "lag",
    "episodes",
    "episodes_without_hold",
    "frames",
    "keyframe_dropped_fraction",
    "phases",
    "transition_gt_sustained_fraction",
    "transition_gt_approach_fraction",
    "per_task",
    "episodes_too_short",
]
#: Keys of the whole run beside the first lag's (by_lag holds one SUMMARY_KEYS dict per lag).
RUN_KEYS = [
    "episodes_length_mismatch",
    "episodes_rate_mismatch",
    "episodes_failed",
    "intra_only_views",
    "sampling",
    "by_lag",
]
PHASE_KEYS = ["ratio_mean", "ratio_se", "frame_share_mean", "change_share_mean", "episodes"]
NAMES = ["approach", "transition", "sustained", "post_contact", "between"]
TACTILE = ["left_wrist_left_tactile", "left_wrist_right_tactile"]


# -- a straightforward reference implementation of the protocol, written from docs/design.md -------


def _decode(path: Path) -> tuple[list[np.ndarray], list[bool]]:
    images, keys = [], []
    with av.open(str(path)) as container:
        for frame in container.decode(video=0):
            images.append(frame.to_ndarray(format="rgb24").astype(np.float64))
            keys.append(bool(frame.key_frame))
    return images, keys


def _reference_episode(ep: Path, lag: int) -> dict:
    width = pl.read_csv(ep / "observation.state.joint_position" / "data.csv")["gripper"].to_numpy() * 1000
    decoded = [_decode(ep / f"observation.image.{v}" / "video.mp4") for v in TACTILE]
    n = min(len(width), *(len(images) for images, _ in decoded))
    c = [None] * n
    for t in range(lag, n):
        c[t] = sum(np.mean(np.abs(images[t] - images[t - lag])) for images, _ in decoded) / len(decoded)
    kept = [
        t >= lag and not any(keys[j] for _, keys in decoded for j in range(t - lag, t + 1)) for t in range(n)
    ]
    w = width[:n]
    wf = [float(np.median([w[min(max(t + j, 0), n - 1)] for j in range(-2, 3)])) for t in range(n)]
    moving = [t > 0 and abs(wf[t] - wf[t - 1]) * 30 > 10 for t in range(n)]
    movements = []
    t = 0
    while t < n:
        if moving[t]:
            a = t
            while t + 1 < n and moving[t + 1]:
                t += 1
            net = wf[t] - wf[a - 1]
            if net < -3:
                movements.append(("close", a, t))
            elif net > 3:
                movements.append(("open", a, t))
        t += 1
    holds = []
    for m0, m1 in itertools.pairwise(movements):
        if m0[0] == "close" and m1[0] == "open" and m1[1] - (m0[2] + 1) >= 15:
            holds.append((m0[2] + 1, m1[1]))
    labels = []
    for t in range(n):
        if not holds:
            labels.append("none")
        elif any(b - 8 <= t < b + 8 for h in holds for b in h):
            labels.append("transition")
        elif any(s <= t < e for s, e in holds):
            labels.append("sustained")
        elif t < holds[0][0]:
            labels.append("approach")
        elif t >= holds[-1][1]:
            labels.append("post_contact")
        else:
            labels.append("between")
    return {"c": c, "kept": kept, "labels": labels, "holds": holds, "n": n}


def _reference_summary(root: Path, lag: int) -> dict:
    episodes = sorted(p.parent for p in root.rglob("metadata.json"))
    per = []
    candidates = dropped = 0
    for ep in episodes:
        r = _reference_episode(ep, lag)
        r["task"] = json.loads((ep / "metadata.json").read_text())["language_instruction"]
        candidates += max(0, r["n"] - lag)
        dropped += sum(1 for t in range(lag, r["n"]) if not r["kept"][t])
        per.append(r)
    analysed = [r for r in per if r["holds"]]
    out: dict = {"episodes": len(analysed), "episodes_without_hold": len(per) - len(analysed)}
    out["frames"] = sum(sum(r["kept"]) for r in analysed)
    out["keyframe_dropped_fraction"] = dropped / candidates
    ratios: dict[str, list] = {p: [] for p in NAMES}
    shares: dict[str, list] = {p: [] for p in NAMES}
    changes: dict[str, list] = {p: [] for p in NAMES}
    for r in analysed:
        kept_c = [r["c"][t] for t in range(r["n"]) if r["kept"][t]]
        mean_c = sum(kept_c) / len(kept_c)
        r["ratio"] = {}
        for p in NAMES:
            in_p = [r["c"][t] for t in range(r["n"]) if r["kept"][t] and r["labels"][t] == p]
            shares[p].append(len(in_p) / len(kept_c))
            changes[p].append(sum(in_p) / sum(kept_c))
            if in_p:
                r["ratio"][p] = (sum(in_p) / len(in_p)) / mean_c
                ratios[p].append(r["ratio"][p])
    out["phases"] = {
        p: {
            "ratio_mean": statistics.mean(ratios[p]) if ratios[p] else None,
            "ratio_se": statistics.stdev(ratios[p]) / math.sqrt(len(ratios[p]))
            if len(ratios[p]) > 1
            else None,
            "frame_share_mean": statistics.mean(shares[p]),
            "change_share_mean": statistics.mean(changes[p]),
            "episodes": len(ratios[p]),
        }
        for p in NAMES
    }
    both = [r for r in analysed if "transition" in r["ratio"] and "sustained" in r["ratio"]]
    out["transition_gt_sustained_fraction"] = sum(
        r["ratio"]["transition"] > r["ratio"]["sustained"] for r in both
    ) / len(both)
    both = [r for r in analysed if "transition" in r["ratio"] and "approach" in r["ratio"]]
    out["transition_gt_approach_fraction"] = sum(
        r["ratio"]["transition"] > r["ratio"]["approach"] for r in both
    ) / len(both)
    out["per_task"] = {}
    for task in sorted({r["task"] for r in analysed}):
        tr = [r["ratio"]["transition"] for r in analysed if r["task"] == task]
        out["per_task"][task] = {
            "episodes": len(tr),
            "transition_ratio_mean": statistics.mean(tr),
            "transition_ratio_se": statistics.stdev(tr) / math.sqrt(len(tr)) if len(tr) > 1 else None,
        }
    out["holds"] = [r["holds"] for r in per]
    return out


def _assert_close(got: object, want: object, where: str = "") -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) >= set(want), where
        for k, v in want.items():
            _assert_close(got[k], v, f"{where}.{k}")
    elif isinstance(want, float):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), where
    else:
        assert got == want, where


# -- the runs -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def q2_run(raw_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("q2")
    run_phases([raw_session], out, workers=2, options=PhaseOptions(lag=1, extra_lags=(5,)))
    return out


def test_writes_every_output(q2_run: Path) -> None:
    names = {p.name for p in q2_run.iterdir()}
    assert {
        "summary.json",
        "episodes.parquet",
        "frames.parquet",
        "report.md",
        "errors.json",
        "run.json",
    } <= names
    assert {"phases.png", "phases.pdf"} <= names
    traces = sorted(n for n in names if n.startswith("trace_") and n.endswith(".png"))
    assert len(traces) == 5  # one per task
    assert all((q2_run / n.replace(".png", ".pdf")).is_file() for n in traces)
    assert json.loads((q2_run / "errors.json").read_text()) == []


def test_summary_has_exactly_the_contract_keys(q2_run: Path) -> None:
    data = json.loads((q2_run / "summary.json").read_text())
    assert list(data) == SUMMARY_KEYS + RUN_KEYS
    assert list(data["phases"]) == NAMES
    for p in NAMES:
        assert list(data["phases"][p]) == PHASE_KEYS
    for t in data["per_task"].values():
        assert list(t) == ["episodes", "transition_ratio_mean", "transition_ratio_se", "phases"]
        assert list(t["phases"]) == NAMES
    assert list(data["by_lag"]) == ["1", "5"]
    assert all(list(v) == SUMMARY_KEYS for v in data["by_lag"].values())
    # the single-lag keys are the first lag's, unchanged
    assert {k: data[k] for k in SUMMARY_KEYS} == data["by_lag"]["1"]
    assert data["episodes_failed"] == 0 and data["episodes_too_short"] == 0
    assert Summary.from_dict(data).to_dict() == data


def test_summary_equals_the_reference_computation(q2_run: Path, raw_session: Path) -> None:
    ref = _reference_summary(raw_session, lag=1)
    holds = ref.pop("holds")
    data = json.loads((q2_run / "summary.json").read_text())
    assert data["lag"] == 1
    _assert_close(data, ref)
    episodes = pl.read_parquet(q2_run / "episodes.parquet")
    assert episodes["holds"].to_list() == [len(h) for h in holds]


def test_lag_5_reproduces_the_reference_alone_and_beside_lag_1(
    q2_run: Path, raw_session: Path, tmp_path: Path
) -> None:
    summary = run_phases([raw_session], tmp_path, options=PhaseOptions(lag=5), figures=False)
    ref = _reference_summary(raw_session, lag=5)
    ref.pop("holds")
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["lag"] == 5 and summary.lag == 5
    _assert_close(data, ref)
    # --lag 1,5 from one decode gives exactly the separate lag-5 run
    both = json.loads((q2_run / "summary.json").read_text())
    assert both["by_lag"]["5"] == data["by_lag"]["5"]
    text = (q2_run / "report.md").read_text()
    assert "## Robustness across lags" in text and "| | lag 1 | lag 5 |" in text


def test_tables_hold_one_row_per_episode_and_per_frame(q2_run: Path) -> None:
    episodes = pl.read_parquet(q2_run / "episodes.parquet")
    frames = pl.read_parquet(q2_run / "frames.parquet")
    assert episodes.height == 5
    for col in ["source", "task", "frames", "holds", "dropped_keyframe_frames", "transition_ratio"]:
        assert col in episodes.columns
    for p in NAMES:
        assert {f"{p}_ratio", f"{p}_frame_share", f"{p}_change_share"} <= set(episodes.columns)
    assert frames.columns == ["episode_index", "episode", "frame", "c_t", "kept", "phase", "width_mm"]
    assert frames.height == episodes["frames"].sum()
    per_ep = frames.group_by("episode_index").agg(pl.col("kept").sum()).sort("episode_index")
    assert per_ep["kept"].to_list() == episodes["kept_frames"].to_list()
    assert set(frames["phase"].unique()) <= {*NAMES, "none"}
    assert frames.filter(pl.col("frame") == 0)["c_t"].null_count() == 5


def test_report_reads_like_the_paper(q2_run: Path) -> None:
    text = (q2_run / "report.md").read_text()
    data = json.loads((q2_run / "summary.json").read_text())
    tr = data["phases"]["transition"]
    assert (
        f"transition windows hold {100 * tr['frame_share_mean']:.1f}% of frames and "
        f"{100 * tr['change_share_mean']:.1f}% of the change"
    ) in text
    assert "## Per task" in text
    for task in data["per_task"]:
        assert f"| {task} | 1 |" in text
    assert "![phases](phases.png)" in text
    # one episode per task: no SE, and the text says so instead of printing a ranking as fact
    assert "(one episode, no SE)" in text and "the ranking is not significant" in text
    assert "between objects (not a paper phase)" in text


def test_per_task_draws_at_a_fixed_stride(tmp_path: Path) -> None:
    rig = PhaseRig.from_schema(default_schema())
    jobs = []
    for i in range(10):
        for task in ("a", "b"):
            folder = tmp_path / task / f"episode_{i:04d}"
            folder.mkdir(parents=True)
            jobs.append(
                EpisodeJob(source="s", reader=FolderEpisode(folder, root=tmp_path), task=task, rig=rig)
            )
    chosen = select_per_task(jobs, 4, rule=SamplingRule.EXACT)
    for task in ("a", "b"):
        picked = [j.episode for j in chosen if j.task == task]
        assert picked == [f"{task}/episode_{i:04d}" for i in (0, 2, 5, 7)]
    assert len(select_per_task(jobs, 20)) == 20
    # the paper's fixed stride max(1, L // n): 10 // 4 = 2, so 5 per task
    chosen = select_per_task(jobs, 4)
    assert [j.episode for j in chosen if j.task == "a"] == [f"a/episode_{i:04d}" for i in (0, 2, 4, 6, 8)]
    assert sampling_counts(jobs, 4)["b"] == {"episodes": 10, "stride": 2, "drawn": 5}


@pytest.mark.parametrize(
    ("length", "stride", "drawn"), [(59, 1, 59), (60, 1, 60), (119, 1, 119), (121, 2, 61), (180, 3, 60)]
)
def test_integer_stride_by_hand(length: int, stride: int, drawn: int) -> None:
    got = stride_indices(length, 60)
    assert len(got) == drawn and got == list(range(0, length, stride))
    assert len(stride_indices(length, 60, SamplingRule.EXACT)) == min(60, length)


def test_cli_runs_and_reports(plug_session: Path, tmp_path: Path) -> None:
    out = tmp_path / "q2"
    result = CliRunner().invoke(
        app,
        [
            "phases",
            str(plug_session),
            "--out",
            str(out),
            "--workers",
            "1",
            "--per-task",
            "2",
            "--sampling",
            "exact",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "2 episodes analysed (0 without a hold, 0 failed)" in result.output
    data = json.loads((out / "summary.json").read_text())
    assert data["episodes"] == 2
    assert data["sampling"] == {
        "Pick up the plug and insert it into the power strip.": {"episodes": 3, "stride": 0, "drawn": 2}
    }
    assert "## Sampling" in (out / "report.md").read_text()


def test_cli_bad_source_exits_2(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["phases", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "does not exist; check the path" in result.output


def test_cli_bad_option_exits_2(plug_session: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["phases", str(plug_session), "--out", str(tmp_path), "--median-window", "4"]
    )
    assert result.exit_code == 2
    assert "median_window must be an odd number" in result.output


def test_a_corrupt_episode_is_reported_and_the_rest_analysed(plug_session: Path, tmp_path: Path) -> None:
    root = tmp_path / "raw"
    shutil.copytree(plug_session / "2025-01-15", root / "2025-01-15")
    video = (
        root
        / "2025-01-15"
        / "operator_a"
        / "episode_0001"
        / "observation.image.left_wrist_left_tactile"
        / "video.mp4"
    )
    video.write_bytes(video.read_bytes()[:2000])
    # and one whose task cannot be planned: a failure found before any decode is counted too
    meta = root / "2025-01-15" / "operator_a" / "episode_0002" / "metadata.json"
    meta.write_text(
        json.dumps({k: v for k, v in json.loads(meta.read_text()).items() if k != "language_instruction"})
    )
    out = tmp_path / "q2"
    result = CliRunner().invoke(
        app, ["phases", str(root), "--out", str(out), "--workers", "2", "--no-figures"]
    )
    assert result.exit_code == 1, result.output
    assert "1 episodes analysed (0 without a hold, 2 failed)" in result.output
    errors = json.loads((out / "errors.json").read_text())
    assert [e["episode"] for e in errors] == [
        "2025-01-15/operator_a/episode_0002",
        "2025-01-15/operator_a/episode_0001",
    ]
    errors = errors[1:]
    assert errors[0]["error"] == "DecodeError" and "corrupt or truncated" in errors[0]["message"]


def test_gop_2_streams_warn_that_nothing_is_left(episode_factory, tmp_path: Path) -> None:
    from tests.phases.conftest import LEFT, RIGHT, flat_frames
    from tests.phases.test_segment import grasp

    width = grasp(30)
    views = {LEFT: flat_frames(range(len(width))), RIGHT: flat_frames(range(len(width)))}
    ep = episode_factory(width_mm=width, views=views, gop=2)
    warnings: list[str] = []
    summary = run_phases([ep.parent], tmp_path / "q2", warn=warnings.append)
    assert summary.episodes == 1 and summary.frames == 0
    assert summary.keyframe_dropped_fraction == 1.0
    assert summary.phases["transition"].ratio_mean is None
    assert "keyframe-artifact removal dropped 100.0% of candidate frames" in warnings[0]
    assert warnings[0] in json.loads((tmp_path / "q2" / "run.json").read_text())["warnings"]
    assert "## Warnings" in (tmp_path / "q2" / "report.md").read_text()


def test_cli_bad_schema_exits_2(plug_session: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["phases", str(plug_session), "--out", str(tmp_path), "--schema", str(tmp_path / "rig.yaml")]
    )
    assert result.exit_code == 2
    assert "rig.yaml does not exist (use a path, or a shipped schema" in result.output


def test_parallel_outcomes_equal_serial_ones_in_job_order(raw_session: Path) -> None:
    """This process works beside the pool: outcomes still come back complete and in order."""
    from tacdata.phases.plan import plan_sources
    from tacdata.phases.run import iter_outcomes

    jobs = plan_sources([raw_session]).jobs
    assert len(jobs) == 5
    serial = list(iter_outcomes(jobs, options=PhaseOptions(), workers=1))
    for workers in (2, 3):
        parallel = list(iter_outcomes(jobs, options=PhaseOptions(), workers=workers))
        assert [o.episode for o in parallel] == [j.episode for j in jobs]
        for a, b in zip(serial, parallel, strict=True):
            np.testing.assert_array_equal(a.c_t, b.c_t)
            np.testing.assert_array_equal(a.phase, b.phase)
