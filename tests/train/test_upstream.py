"""The upstream TacPAC per-sample dict, consumed by code written against the upstream keys."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import torch

from tacdata.errors import DatasetError
from tacdata.train import DatasetIndex, Stage1Dataset, Stage2Dataset, collate, to_upstream


@pytest.fixture(scope="module")
def stage2(train_dataset: Path) -> Stage2Dataset:
    return Stage2Dataset(train_dataset, index=DatasetIndex.open(train_dataset), tactile_source="canvas")


def _upstream_consumer(examples: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    """What upstream model code does with a list of loader dicts (keys and shapes only)."""
    views = [torch.stack([ex["image"][v] for ex in examples]) for v in range(len(examples[0]["image"]))]
    for video in views:
        _b, c, t, _h, _w = video.shape
        if t <= 1 or t % 4 != 1 or c != 3:
            raise ValueError(f"video frames must satisfy T > 1 and T % 4 == 1, got {video.shape}")
    is_tac = torch.stack([ex["image_is_tactile"] for ex in examples])
    tactile_keys = [k for k in examples[0]["image_video_keys"] if "tactile" in k]
    assert is_tac[0].sum() == len(tactile_keys)
    state = torch.stack([ex["state"] for ex in examples])  # [B, 1, D]
    actions = torch.stack([ex["actions"] for ex in examples])  # [B, H, D]
    mask = torch.stack([ex["action_mask"] for ex in examples])
    loss = ((actions * mask).pow(2).sum() / mask.sum().clamp(min=1)).detach()
    out = {"state": state, "actions": actions, "loss": loss}
    if "tactile_now" in examples[0]:
        out["tactile_now"] = torch.stack([ex["tactile_now"] for ex in examples])  # [B, K, V_tac, C, H, W]
        out["tactile_offset"] = torch.stack([ex["tactile_offset"] for ex in examples])
    _ = [str(ex["lang"]) for ex in examples], [float(ex["fps"]) for ex in examples]
    return out


def test_upstream_keys_shapes_and_dtypes(stage2: Stage2Dataset) -> None:
    s = stage2[stage2.index.episodes[0].length - 10]  # near the end: padded rows
    up = to_upstream(s)
    assert set(up) == {
        "image",
        "view_mask",
        "lang",
        "fps",
        "state",
        "actions",
        "action_mask",
        "image_is_tactile",
        "image_video_keys",
        "tactile_now",
        "tactile_offset",
    }
    assert [tuple(v.shape) for v in up["image"]] == [(3, 13, 256, 256)] * 2 + [(3, 13, 128, 128)] * 2
    assert all(v.dtype == torch.uint8 for v in up["image"])
    assert up["image_is_tactile"].tolist() == [False, False, True, True]
    assert up["image_video_keys"] == [
        "observation.images.third_view",
        "observation.images.left_wrist_view",
        "observation.images.left_wrist_left_tactile",
        "observation.images.left_wrist_right_tactile",
    ]
    assert up["state"].shape == (1, 8) and up["state"].dtype == torch.float32
    assert up["actions"].shape == (48, 8) and up["action_mask"].shape == (48, 8)
    assert up["action_mask"].dtype == torch.bool
    assert up["action_mask"][:10].all() and not up["action_mask"][10:].any()
    assert up["tactile_now"].shape == (4, 2, 3, 128, 128) and up["tactile_offset"].shape == (4,)
    assert isinstance(up["lang"], str) and up["fps"] == 30.0
    # the tactile views of the clip are the canvas's tactile tiles
    assert torch.equal(up["image"][2][:, 0], s["frames"][0, :, 0:128, 512:640])


def test_upstream_dicts_accepted_by_upstream_style_code(stage2: Stage2Dataset) -> None:
    examples = [to_upstream(stage2[i]) for i in (0, 50, 400)]
    out = _upstream_consumer(examples)
    assert out["tactile_now"].shape == (3, 4, 2, 3, 128, 128) and out["state"].shape == (3, 1, 8)
    stage1 = [to_upstream(Stage1Dataset.__getitem__(stage2, i)) for i in (1, 2)]
    assert "tactile_now" not in _upstream_consumer(stage1)


def test_canvas_as_a_single_view(stage2: Stage2Dataset) -> None:
    up = to_upstream(stage2[3], views="canvas")
    assert [tuple(v.shape) for v in up["image"]] == [(3, 13, 256, 640)]
    assert up["image_is_tactile"].tolist() == [False]
    with pytest.raises(DatasetError, match="views='grid' must be 'tiles' or 'canvas'"):
        to_upstream(stage2[3], views="grid")


def test_collate_batches_both_forms(stage2: Stage2Dataset) -> None:
    samples = [stage2[i] for i in (5, 6, 7)]
    batch = collate(samples)
    assert batch["frames"].shape == (3, 13, 3, 256, 640)
    assert torch.equal(batch["frames"][1], samples[1]["frames"])
    assert batch["actions"].shape == (3, 48, 8) and batch["tactile_now"].shape == (3, 4, 2, 3, 128, 128)
    assert batch["task"] == [s["task"] for s in samples] and batch["fps"].tolist() == [30.0] * 3
    up = collate([to_upstream(s) for s in samples])
    assert [tuple(v.shape) for v in up["image"]] == [(3, 3, 13, 256, 256)] * 2 + [(3, 3, 13, 128, 128)] * 2
    assert torch.equal(up["image"][3][2], to_upstream(samples[2])["image"][3])
    assert up["state"].shape == (3, 1, 8) and up["image_is_tactile"].shape == (3, 4)
    with pytest.raises(DatasetError, match="cannot collate an empty batch"):
        collate([])


def test_plain_dataset_needs_canvas_views(plain_dataset: Path) -> None:
    ds = Stage1Dataset(plain_dataset, progress=False)
    with pytest.raises(DatasetError, match="the sample has no canvas layout"):
        to_upstream(ds[0])
    assert len(to_upstream(ds[0], views="canvas")["image"]) == 1
