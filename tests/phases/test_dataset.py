"""Phases on datasets from ``tacdata ingest``: same numbers as the raw session, warnings, write-back."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from tacdata.dataset import TacdataDataset
from tacdata.errors import DatasetError
from tacdata.phases import PhaseOptions, run_phases
from tacdata.phases.dataset import DatasetEpisode
from tacdata.phases.jobs import DatasetRigOptions
from tacdata.phases.plan import plan_sources
from tacdata.phases.writeback import C_T_FEATURE, KEPT_FEATURE, PHASE_FEATURE


@pytest.fixture(scope="module")
def two_episodes(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two of the plug episodes as their own raw session."""
    root = tmp_path_factory.mktemp("raw2")
    for name in ("episode_0000", "episode_0002"):
        shutil.copytree(plug_session / "2025-01-15" / "operator_a" / name, root / "s" / name)
    return root


@pytest.fixture(scope="module")
def copy_dataset(two_episodes: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The two episodes ingested with per-view features, tactile bitstreams copied."""
    from tacdata.ingest import ingest
    from tacdata.ingest.options import TactileMode
    from tacdata.schema import default_schema

    out = tmp_path_factory.mktemp("ds") / "plug"
    ingest(
        [two_episodes],
        schema=default_schema(),
        out=out,
        view_features=True,
        tactile_mode=TactileMode.COPY,
        workers=2,
    )
    return out


def test_dataset_episodes_decode_their_own_frames(copy_dataset: Path) -> None:
    plan = plan_sources([copy_dataset])
    assert plan.warnings == [] and len(plan.jobs) == 2
    reader = plan.jobs[0].reader
    assert isinstance(reader, DatasetEpisode)
    frames = list(reader.iter_frames("observation.images.left_wrist_left_tactile", threads=False))
    assert len(frames) == reader.length
    assert [f.index for f in frames if f.keyframe][:2] == [0, 120]
    assert (
        plan.jobs[0].rig.gripper.key == "observation.state" and plan.jobs[0].rig.gripper.column == "gripper"
    )
    width = reader.read_table("observation.state").columns["gripper"]
    assert len(width) == reader.length and 0 < width.min() < width.max() < 0.1


def test_copied_tactile_streams_give_the_raw_session_numbers(
    copy_dataset: Path, two_episodes: Path, tmp_path: Path
) -> None:
    raw = run_phases([two_episodes], tmp_path / "raw", figures=False).to_dict()
    ds = run_phases([copy_dataset], tmp_path / "ds", figures=False).to_dict()
    assert ds["episodes"] == raw["episodes"] == 2
    assert ds["frames"] == raw["frames"]
    assert ds["keyframe_dropped_fraction"] == raw["keyframe_dropped_fraction"]
    for phase, values in raw["phases"].items():
        for key, value in values.items():
            want = value if value is None else pytest.approx(value, rel=1e-9)
            assert ds["phases"][phase][key] == want, (phase, key)
    assert ds["per_task"].keys() == raw["per_task"].keys()


def test_short_gop_and_canvas_only_datasets_warn(copy_dataset: Path, tmp_path: Path) -> None:
    short = tmp_path / "short"
    shutil.copytree(copy_dataset / "meta", short / "meta")
    info = json.loads((short / "meta" / "info.json").read_text())
    for key, feature in info["features"].items():  # the format owner's per-feature entries
        if "tactile" in key:
            feature["tacdata"].update(mode="encode", gop=2)
    (short / "meta" / "info.json").write_text(json.dumps(info))
    plan = plan_sources([short])
    assert len(plan.warnings) == 2
    assert (
        "observation.images.left_wrist_left_tactile was encoded with GOP 2, too short for "
        in plan.warnings[0]
    )
    assert "removal drops about 100% of frames at lag 1" in plan.warnings[0]

    canvas = tmp_path / "canvas"
    shutil.copytree(copy_dataset / "meta", canvas / "meta")
    info = json.loads((canvas / "meta" / "info.json").read_text())
    info["features"] = {k: f for k, f in info["features"].items() if "tactile" not in k}
    (canvas / "meta" / "info.json").write_text(json.dumps(info))
    plan = plan_sources([canvas])
    assert plan.jobs == []
    assert "only the canvas/visual videos are stored (observation.images.canvas, " in plan.warnings[0]
    assert "no tactile view features" in plan.warnings[0]


def test_real_lerobot_datasets(external: Path, tmp_path: Path) -> None:
    plan = plan_sources([external / "rerun" / "lerobot" / "v30_apple_storage"])
    assert plan.jobs == []
    assert "only the canvas/visual videos are stored (observation.image)" in plan.warnings[0]
    with pytest.raises(DatasetError, match=r"this is LeRobot v2\.1; tacdata and lerobot 0\.4\.4 read v3\.0"):
        plan_sources([external / "lerobot-v21-unitree-g1"])


@pytest.mark.slow
def test_write_back_adds_per_frame_features(copy_dataset: Path, tmp_path: Path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from tacdata.dataset.check import check_dataset

    ds_root = tmp_path / "plug"
    shutil.copytree(copy_dataset, ds_root)
    out = tmp_path / "q2"
    run_phases([ds_root], out, figures=False, write_back=True)
    run_phases([ds_root], out, figures=False, write_back=True, options=PhaseOptions(lag=1))  # replaces
    report = check_dataset(ds_root, decode=False)
    assert report.ok, [f.message for f in report.errors]
    ds = LeRobotDataset("tacdata/plug", root=ds_root, video_backend="pyav")
    assert {C_T_FEATURE, KEPT_FEATURE, PHASE_FEATURE} <= set(ds.meta.features)
    data = ds.hf_dataset.with_format("numpy")
    frames = pl.read_parquet(out / "frames.parquet")
    np.testing.assert_allclose(
        np.asarray(data[C_T_FEATURE], dtype=np.float64), frames["c_t"].fill_null(0.0).to_numpy(), rtol=1e-6
    )
    assert np.asarray(data[KEPT_FEATURE]).tolist() == frames["kept"].to_list()
    codes = {"none": -1, "approach": 0, "transition": 1, "sustained": 2, "post_contact": 3, "between": 4}
    assert np.asarray(data[PHASE_FEATURE]).tolist() == [codes[p] for p in frames["phase"]]
    info = json.loads((ds_root / "meta" / "info.json").read_text())
    entry = info["features"][PHASE_FEATURE]["tacdata"]  # kept by LeRobot's tools, like every entry
    assert entry["labels"]["1"] == "transition" and entry["options"]
    assert TacdataDataset.open(ds_root).require_layout() is not None
    assert not ds_root.with_name("plug.phases-tmp").exists()


def test_audit_on_a_dataset_names_lerobot_episode_indices_and_lerobot_deletes_them(
    copy_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The exclusion list is what ``lerobot-edit-dataset --operation.type delete_episodes
    --operation.episode_indices "$(cat FILE)"`` takes: LeRobot's own tool deletes them."""
    import sys

    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.scripts import lerobot_edit_dataset

    from tacdata.audit import read_exclusion_list, run_audit, write_exclusion_list

    ds_root = tmp_path / "plug"
    shutil.copytree(copy_dataset, ds_root)
    result = run_audit([ds_root], tmp_path / "audit", figures=False, workers=1)
    assert result["exclude_indices"] == "dataset episode_index"
    rows = pl.read_parquet(tmp_path / "audit" / "audit.parquet")
    assert rows["dataset_episode_index"].to_list() == [0, 1]
    # bitrate of each episode's span of the shared MP4, from its packets
    assert all(v > 0 for v in rows["observation.images.left_wrist_left_tactile.bitrate_kbps"].to_list())
    exclude = write_exclusion_list(tmp_path / "exclude.json", [1])
    assert exclude.read_text() == "[1]\n" and read_exclusion_list(exclude) == [1]
    monkeypatch.setattr(
        sys,
        "argv",
        [
            "lerobot-edit-dataset",
            "--repo_id=tacdata/plug",
            f"--root={ds_root}",
            "--new_repo_id=kept",
            "--operation.type=delete_episodes",
            f"--operation.episode_indices={exclude.read_text().strip()}",  # "$(cat FILE)"
        ],
    )
    lerobot_edit_dataset.main()
    kept = LeRobotDataset("kept", root=ds_root / "kept", video_backend="pyav")
    assert kept.meta.total_episodes == 1
    assert kept.meta.total_frames == rows["frames"][0]


def _foreign_dataset(root: Path) -> Path:
    """A LeRobot v3.0 dataset written by LeRobot itself, not tacdata: its own key names, the
    gripper width in millimetres in observation.state, two gel cameras."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from tests.phases.test_segment import grasp

    image = {"dtype": "video", "shape": (64, 64, 3), "names": ["height", "width", "channels"]}
    features = {
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "grip_width_mm"]},
        "observation.images.gel_a": image,
        "observation.images.gel_b": image,
    }
    ds = LeRobotDataset.create("other/lab", fps=30, root=root, features=features, use_videos=True)
    width = grasp(40)
    level = np.full(len(width), 40.0)
    level[26:66] += np.linspace(60, 70, 40)  # the gel pressed through the hold
    for _ in range(2):
        for w, v in zip(width, level, strict=True):
            frame = np.full((64, 64, 3), int(v), dtype=np.uint8)
            ds.add_frame(
                {
                    "observation.state": np.array([0.0, w], dtype=np.float32),
                    "observation.images.gel_a": frame,
                    "observation.images.gel_b": frame,
                    "task": "press the gel",
                }
            )
        ds.save_episode()
    ds.finalize()
    return root


def test_a_foreign_dataset_given_its_gripper_and_tactile_keys(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from tacdata.cli.main import app

    root = _foreign_dataset(tmp_path / "lab")
    with pytest.raises(DatasetError, match="name it with --gripper FEATURE:NAME"):
        plan_sources([root], dataset_rig=DatasetRigOptions(tactile=("observation.images.gel_a",)))
    with pytest.raises(DatasetError, match=r"--tactile observation\.images\.nope: no such video feature"):
        plan_sources([root], dataset_rig=DatasetRigOptions(tactile=("observation.images.nope",)))
    out = tmp_path / "q2"
    args = ["phases", str(root), "--out", str(out), "--gripper", "observation.state:grip_width_mm"]
    args += ["--gripper-scale", "0.001", "--tactile", "observation.images.gel_a"]
    args += ["--tactile", "observation.images.gel_b", "--no-figures", "--workers", "1", "--no-drop-keyframes"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "2 episodes analysed (0 without a hold, 0 failed)" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["phases"]["transition"]["ratio_mean"] > 1.5
    assert summary["episodes_rate_mismatch"] == 0  # LeRobot's timestamps agree with its fps
