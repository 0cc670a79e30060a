"""The upstream TacPAC loader's per-sample dict, and a collate for batches of samples.

Upstream code (a starVLA-style loader) hands its model one dict per sample:
``image`` (list of ``[3, T, H, W]`` uint8 views), ``image_is_tactile`` (bool ``[V]``),
``image_video_keys``, ``view_mask``, ``lang``, ``state`` ``[1, D]``, ``actions`` ``[H, D]``,
``action_mask`` ``[H, D]`` (false on padded rows) and ``fps``; Stage 2 adds ``tactile_now``
``[K, V_tac, 3, h, w]`` and ``tactile_offset`` ``[K]``. :func:`to_upstream` builds exactly that
from a :class:`Stage1Dataset`/:class:`Stage2Dataset` sample, views cropped from the canvas.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from typing import Any

import torch

from tacdata.canvas import CanvasLayout, TileKind
from tacdata.errors import DatasetError

__all__ = ["VIEW_KEY_PREFIX", "collate", "to_upstream"]

#: Upstream names views after their LeRobot video features; tactile ones contain "tactile".
VIEW_KEY_PREFIX = "observation.images."


@functools.lru_cache(maxsize=16)
def _layout(text: str) -> CanvasLayout:
    return CanvasLayout.from_dict(json.loads(text))


def to_upstream(sample: Mapping[str, Any], *, views: str = "tiles") -> dict[str, Any]:
    """The upstream TacPAC per-sample dict of one Stage-1 or Stage-2 sample.

    Args:
        sample: One item of :class:`Stage1Dataset` or :class:`Stage2Dataset`.
        views: ``"tiles"``: one view per canvas tile (visual 256x256, tactile 128x128),
            cropped without copying; ``"canvas"``: the whole canvas as a single visual view.

    Raises:
        DatasetError: ``views="tiles"`` on a sample without a canvas layout.
    """
    frames: torch.Tensor = sample["frames"]  # [T, 3, H, W]
    if views == "canvas":
        images = [frames.permute(1, 0, 2, 3)]
        keys = ["observation.images.canvas"]
        tactile = [False]
    elif views == "tiles":
        if not sample.get("layout"):
            raise DatasetError("the sample has no canvas layout (meta/tacdata.json); use views='canvas'")
        layout = _layout(sample["layout"])
        images = [frames[:, :, t.y : t.y + t.h, t.x : t.x + t.w].permute(1, 0, 2, 3) for t in layout.tiles]
        keys = [VIEW_KEY_PREFIX + t.name for t in layout.tiles]
        tactile = [t.kind is TileKind.TACTILE for t in layout.tiles]
    else:
        raise DatasetError(f"views={views!r} must be 'tiles' or 'canvas'")
    actions: torch.Tensor = sample["actions"]
    valid = ~sample["actions_is_pad"]
    out: dict[str, Any] = {
        "image": images,
        "view_mask": [True] * len(images),
        "lang": sample["task"],
        "fps": float(sample["fps"]),
        "state": sample["state"].reshape(1, -1).to(torch.float32),
        "actions": actions.to(torch.float32),
        "action_mask": valid[:, None].expand(actions.shape).clone(),
        "image_is_tactile": torch.tensor(tactile, dtype=torch.bool),
        "image_video_keys": keys,
    }
    if "tactile_now" in sample:
        out["tactile_now"] = sample["tactile_now"]
        out["tactile_offset"] = sample["tactile_offset"].to(torch.int64)
    return out


def collate(samples: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Batch samples (tacdata or upstream form): tensors stacked, per-view lists stacked per view.

    Strings and other values become lists. Frames in ``channels_last`` memory stay in that
    layout, so batching copies memory once without transposing it.
    """
    if not samples:
        raise DatasetError("cannot collate an empty batch")
    return {key: _stack([s[key] for s in samples], key) for key in samples[0]}


def _stack(values: list[Any], key: str) -> Any:
    first = values[0]
    if isinstance(first, torch.Tensor):
        if any(v.shape != first.shape for v in values):
            raise DatasetError(f"cannot batch {key!r}: shapes differ ({first.shape} vs others)")
        return _stack_tensors(values)
    if isinstance(first, list) and first and isinstance(first[0], torch.Tensor):
        return [_stack([v[i] for v in values], f"{key}[{i}]") for i in range(len(first))]
    if isinstance(first, float | int) and not isinstance(first, bool):
        return torch.tensor(values)
    return list(values)


def _stack_tensors(values: list[torch.Tensor]) -> torch.Tensor:
    first = values[0]
    perm = _storage_order(first) or list(range(first.dim()))
    # Allocate in the samples' own memory order, then view it back in logical order. Copies
    # go through numpy: torch's would wake its OpenMP pool, whose spinning threads slow the
    # video decoder sharing the process (num_workers=0).
    out = _empty(first, [len(values), *(first.shape[d] for d in perm)])
    out_np = out.numpy()
    for i, v in enumerate(values):
        out_np[i] = v.permute(perm).numpy()
    inverse = [0] + [1 + perm.index(d) for d in range(first.dim())]
    return out.permute(inverse)


def _empty(like: torch.Tensor, shape: list[int]) -> torch.Tensor:
    """A new tensor; in shared memory inside a ``DataLoader`` worker (no copy when sent back)."""
    if torch.utils.data.get_worker_info() is None:
        return torch.empty(shape, dtype=like.dtype)
    numel = 1
    for n in shape:
        numel *= n
    # torch's private storage API carries no annotations; it is how DataLoader workers share memory
    storage = like._typed_storage()._new_shared(numel, device=like.device)  # type: ignore[no-untyped-call]
    return like.new(storage).resize_(shape)


def _storage_order(t: torch.Tensor) -> list[int] | None:
    """Dims from outermost to innermost in memory, when not already contiguous order."""
    if t.dim() < 2 or t.is_contiguous():
        return None
    strides = t.stride()
    order = sorted(range(t.dim()), key=lambda d: (-strides[d], d))
    if order == list(range(t.dim())):
        return None
    probe = t.permute(*order)
    return order if probe.is_contiguous() else None
