"""Stage-1 samples on a dataset made by ``tacdata ingest``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from tacdata.errors import DatasetError, SchemaError
from tacdata.train import ChunkSpec, NormMode, Stage1Dataset, to_absolute, unnormalize_actions


@pytest.fixture(scope="module")
def stage1(train_dataset: Path) -> Stage1Dataset:
    return Stage1Dataset(train_dataset, progress=False)


def _raw(root: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(sorted((root / "data").glob("*/*.parquet"))[0])
    return {
        "state": np.stack(table.column("observation.state").to_numpy(zero_copy_only=False)),
        "action": np.stack(table.column("action").to_numpy(zero_copy_only=False)),
        "episode": table.column("episode_index").to_numpy(),
    }


def test_shapes_and_dtypes(stage1: Stage1Dataset) -> None:
    s = stage1[10]
    assert s["frames"].shape == (13, 3, 256, 640) and s["frames"].dtype == torch.uint8
    assert s["frames"].is_contiguous(memory_format=torch.channels_last)
    assert s["frames_is_pad"].shape == (13,) and s["frames_is_pad"].dtype == torch.bool
    assert s["actions"].shape == (48, 8) and s["actions"].dtype == torch.float32
    assert s["actions_is_pad"].shape == (48,) and not s["actions_is_pad"].any()
    assert s["state"].shape == (8,) and s["state_abs"].dtype == torch.float32
    assert s["task"] == "Pick up the plug and insert it into the power strip."
    assert (int(s["episode_index"]), int(s["frame_index"]), int(s["index"])) == (0, 10, 10)
    assert s["fps"] == 30.0
    assert json.loads(s["layout"])["width"] == 640
    assert len(stage1) == sum(e.length for e in stage1.index.episodes.values())


def test_actions_relative_to_state_and_round_trip(stage1: Stage1Dataset, train_dataset: Path) -> None:
    raw = _raw(train_dataset)
    for i in (0, 57, 300):
        s = stage1[i]
        rel = unnormalize_actions(s["actions"].numpy(), stage1.stats)
        np.testing.assert_allclose(rel[:, 7], raw["action"][i : i + 48, 7], atol=1e-6)  # gripper absolute
        np.testing.assert_allclose(rel[:, :7], raw["action"][i : i + 48, :7] - raw["state"][i, :7], atol=1e-6)
        absolute = to_absolute(rel, s["state_abs"].numpy(), stage1.relative_dims)
        np.testing.assert_allclose(absolute, raw["action"][i : i + 48], atol=1e-6)
        np.testing.assert_allclose(
            stage1.stats.state.unnormalize(s["state"].numpy()), raw["state"][i], atol=1e-6
        )


def test_normalised_values_lie_in_unit_interval(stage1: Stage1Dataset) -> None:
    for i in range(0, len(stage1), 97):
        s = stage1._numeric(*stage1.locate(i))
        assert s["actions"].abs().max() <= 1 + 1e-5 and s["state"].abs().max() <= 1 + 1e-5


def test_padding_at_episode_end(stage1: Stage1Dataset, train_dataset: Path) -> None:
    raw = _raw(train_dataset)
    ep = stage1.index.episodes[0]
    last = ep.length - 1
    i = last - 5  # 6 valid actions, frames t and t+4 valid
    s = stage1[i]
    assert s["actions_is_pad"].tolist() == [False] * 6 + [True] * 42
    assert s["frames_is_pad"].tolist() == [False, False] + [True] * 11
    assert torch.equal(s["actions"][6:], s["actions"][5].expand(42, 8))  # the last action repeats
    last_frame = stage1.frames(ep, stage1.index.canvas_key, np.array([last]))
    assert torch.equal(s["frames"][2:], last_frame.expand(11, 3, 256, 640))  # the last frame repeats
    rel = unnormalize_actions(s["actions"].numpy(), stage1.stats)
    np.testing.assert_allclose(rel[5, :7], raw["action"][last, :7] - raw["state"][i, :7], atol=1e-6)
    s_last = stage1[last]
    assert s_last["actions_is_pad"].sum() == 47 and s_last["frames_is_pad"].sum() == 12
    nxt = stage1[last + 1]  # first frame of the next episode: no padding
    assert int(nxt["episode_index"]) == 1 and int(nxt["frame_index"]) == 0 and not nxt["actions_is_pad"].any()


def test_lerobot_decoder_gives_identical_samples(train_dataset: Path, stage1: Stage1Dataset) -> None:
    reference = Stage1Dataset(train_dataset, decoder="lerobot", index=stage1.index, stats=stage1.stats)
    for i in (3, 333, len(stage1) - 2):
        assert torch.equal(reference[i]["frames"], stage1[i]["frames"])


def test_extra_video_features_at_the_same_frames(train_dataset: Path, stage1: Stage1Dataset) -> None:
    ds = Stage1Dataset(
        train_dataset, index=stage1.index, stats=stage1.stats, video_keys=["observation.images.third_view"]
    )
    s = ds[20]
    assert s["video.observation.images.third_view"].shape == (13, 3, 96, 128)


def test_episode_subset_and_statistics_cache(train_dataset: Path, stage1: Stage1Dataset) -> None:
    ds = Stage1Dataset(train_dataset, episodes=[1], index=stage1.index, progress=False)
    assert len(ds) == stage1.index.episodes[1].length
    assert int(ds[0]["episode_index"]) == 1
    np.testing.assert_array_equal(ds.stats.action.max, stage1.stats.action.max)  # whole-dataset stats
    assert ds.stats.key == stage1.stats.key
    cached = list((train_dataset / "meta" / "tacdata_train").glob("norm_stats-*.json"))
    assert [p.name for p in cached] == [f"norm_stats-{stage1.stats.key}.json"]
    other = Stage1Dataset(
        train_dataset,
        index=stage1.index,
        progress=False,
        spec=ChunkSpec(frames=9, frame_stride=4, action_horizon=32),
    )
    assert other.stats.key != stage1.stats.key and other.stats.action_horizon == 32


def test_meanstd_and_raw_modes(train_dataset: Path, stage1: Stage1Dataset) -> None:
    raw = Stage1Dataset(train_dataset, index=stage1.index, normalize=None)
    ms = Stage1Dataset(train_dataset, index=stage1.index, normalize=NormMode.MEANSTD, stats=stage1.stats)
    rel = raw._numeric(*raw.locate(40))["actions"].numpy()
    np.testing.assert_allclose(
        stage1.stats.action.unnormalize(ms._numeric(*ms.locate(40))["actions"].numpy(), NormMode.MEANSTD),
        rel,
        atol=1e-6,
    )


def test_chunk_spec_must_cover_the_horizon() -> None:
    with pytest.raises(SchemaError, match=r"action_horizon=40 must equal \(latent_frames - 1\) \* 4"):
        ChunkSpec(action_horizon=40)
    with pytest.raises(SchemaError, match="frames=12 must be 1 \\+ k\\*4"):
        ChunkSpec(frames=12)
    assert ChunkSpec(frames=9, frame_stride=2, action_horizon=16).latent_frames == 3


def test_bad_arguments(train_dataset: Path, stage1: Stage1Dataset, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"episodes \[7\] are not in the dataset"):
        Stage1Dataset(train_dataset, index=stage1.index, stats=stage1.stats, episodes=[0, 7])
    with pytest.raises(DatasetError, match=r"video feature 'observation\.images\.nope' not in the dataset"):
        Stage1Dataset(
            train_dataset, index=stage1.index, stats=stage1.stats, video_keys=["observation.images.nope"]
        )
    with pytest.raises(
        DatasetError, match=r"relative_dims \[9\] outside the state \(8\) / action \(8\) dims"
    ):
        Stage1Dataset(train_dataset, index=stage1.index, relative_dims=[0, 9])
    with pytest.raises(DatasetError, match=r"no meta/info\.json: not a LeRobot dataset"):
        Stage1Dataset(tmp_path)
    with pytest.raises(IndexError, match="out of range"):
        stage1[len(stage1)]
    with pytest.raises(DatasetError, match="stats were computed for horizon 48 and relative dims"):
        Stage1Dataset(train_dataset, index=stage1.index, stats=stage1.stats, relative_dims=[0, 1])
    with pytest.raises(DatasetError, match="normalize='zscore' must be 'minmax', 'meanstd' or None"):
        Stage1Dataset(train_dataset, index=stage1.index, stats=stage1.stats, normalize="zscore")
    with pytest.raises(DatasetError, match="decoder='torchcodec' must be 'tacdata' or 'lerobot'"):
        Stage1Dataset(train_dataset, index=stage1.index, stats=stage1.stats, decoder="torchcodec")  # type: ignore[arg-type]


def test_missing_state_feature(train_dataset: Path) -> None:
    from tacdata.train import DatasetIndex

    with pytest.raises(DatasetError, match=r"feature 'observation\.joints' not in the dataset"):
        DatasetIndex.open(train_dataset, state_key="observation.joints")


def test_plain_lerobot_dataset_without_tacdata_meta(plain_dataset: Path) -> None:
    ds = Stage1Dataset(plain_dataset, progress=False)
    s = ds[0]
    assert s["layout"] == "" and s["frames"].shape == (13, 3, 256, 640)
