"""Phases on datasets from ``tacdata ingest``: same numbers as the raw session, warnings, write-back."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from tacdata.errors import DatasetError
from tacdata.phases import PhaseOptions, run_phases
from tacdata.phases.dataset import DatasetEpisode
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
    meta = json.loads((short / "meta" / "tacdata.json").read_text())
    for v in meta["video_features"].values():
        v["mode"] = "encode"
    (short / "meta" / "tacdata.json").write_text(json.dumps(meta))
    plan = plan_sources([short])
    assert len(plan.warnings) == 2
    assert (
        "observation.images.left_wrist_left_tactile was encoded with GOP 2, too short for "
        in plan.warnings[0]
    )
    assert "removal drops about 100% of frames at lag 1" in plan.warnings[0]

    canvas = tmp_path / "canvas"
    shutil.copytree(copy_dataset / "meta", canvas / "meta")
    meta["video_features"] = {
        "observation.images.canvas": meta["video_features"]["observation.images.canvas"]
    }
    (canvas / "meta" / "tacdata.json").write_text(json.dumps(meta))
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
    with pytest.raises(DatasetError, match=r"phases reads LeRobot v3\.0 datasets, this one is v2\.1"):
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
    meta = json.loads((ds_root / "meta" / "tacdata.json").read_text())
    assert meta["phases"]["labels"]["1"] == "transition" and "video_features" in meta
    assert not ds_root.with_name("plug.phases-tmp").exists()
