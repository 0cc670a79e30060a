"""The upstream TacPAC loader's per-sample dict, and a collate for batches of samples.

Upstream code (``starVLA``'s ``LeRobotV2Dataset``) hands its model one dict per sample:
``image`` (list of V views ``[3, T, H, W]``, all at ``image_size``; ``[3, H, W]`` when only the
current frame is sent), ``image_is_tactile`` (bool ``[V]``), ``image_video_keys``,
``view_mask``, ``lang``, ``state`` ``[1, D]``, ``actions`` ``[H, D]``, ``action_mask``
``[H, D]`` (false on padded rows) and ``fps``; with a text cache ``context`` ``[L, D]`` and
``context_mask`` ``[L]``; Stage 2 adds ``tactile_now`` ``[K, V_tac, 3, H, W]`` and
``tactile_offset`` ``[K]``. Visual views are uint8; tactile views are float32 in [-1, 1]
flagged tactile (stress, residual) or uint8 unflagged (raw). :func:`to_upstream` builds exactly
that from a :class:`Stage1Dataset`/:class:`Stage2Dataset` sample, plus ``image_is_pad``
(``[T]``, read by the model when present).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from typing import Any

import torch

from tacdata.canvas import CanvasLayout, Fit, TileKind
from tacdata.errors import DatasetError
from tacdata.train.index import VIEW_PREFIX
from tacdata.train.views import fit_view

__all__ = ["DEFAULT_IMAGE_SIZE", "VIEW_KEY_PREFIX", "UpstreamDataset", "collate", "to_upstream"]

#: Upstream names views after their LeRobot video features; tactile ones contain "tactile".
VIEW_KEY_PREFIX = VIEW_PREFIX
#: Upstream's ``datasets.vla_data.image_size`` (``framework.view_image_size``).
DEFAULT_IMAGE_SIZE = (256, 256)


@functools.lru_cache(maxsize=16)
def _layout(text: str) -> CanvasLayout:
    return CanvasLayout.from_dict(json.loads(text))


def to_upstream(
    sample: Mapping[str, Any],
    *,
    views: str = "tiles",
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
    tactile_fit: Fit | str = Fit.STRETCH,
) -> dict[str, Any]:
    """The upstream TacPAC per-sample dict of one Stage-1 or Stage-2 sample.

    Args:
        sample: One item of :class:`Stage1Dataset` or :class:`Stage2Dataset`.
        views: ``"tiles"``: one view per canvas tile, every view at ``image_size``;
            ``"canvas"``: the whole canvas as a single visual view at its own size.
        image_size: ``(H, W)`` of every view (upstream's ``image_size``, 256x256).
        tactile_fit: How tactile views reach ``image_size``: ``"stretch"`` (default: what the
            canvas, upstream's converter and its inference server do, so training sees the
            framing deployment sends) or ``"crop"`` (upstream's training loader: short side
            resize, centre crop). Visual views are always centre-cropped like upstream's.

    Raises:
        DatasetError: ``views="tiles"`` on a sample without a canvas layout.
    """
    frames: torch.Tensor = sample["frames"]  # [T, 3, H, W]
    mode = sample.get("tactile_mode", "raw")
    flagged, grey = mode != "raw", mode == "stress"
    size = (int(image_size[0]), int(image_size[1]))
    if views == "canvas":
        images = [frames]
        keys = [VIEW_KEY_PREFIX + "canvas"]
        tactile = [False]
    elif views == "tiles":
        if not sample.get("layout"):
            raise DatasetError("the sample has no canvas layout (meta/info.json); use views='canvas'")
        layout = _layout(sample["layout"])
        maps = sample.get("tactile")  # [T, V_tac, 3, h, w]
        images, keys, tactile = [], [], []
        j = 0
        for t in layout.tiles:
            if t.kind is TileKind.TACTILE:
                view = maps[:, j] if maps is not None else frames[:, :, t.y : t.y + t.h, t.x : t.x + t.w]
                images.append(fit_view(view, size, tactile_fit, grey=grey))
                tactile.append(flagged)
                j += 1
            else:
                images.append(fit_view(frames[:, :, t.y : t.y + t.h, t.x : t.x + t.w], size, Fit.CROP))
                tactile.append(False)
            keys.append(VIEW_KEY_PREFIX + t.name)
    else:
        raise DatasetError(f"views={views!r} must be 'tiles' or 'canvas'")
    # [T, 3, H, W] -> upstream's [3, T, H, W]; a single current frame stays [3, H, W]
    images = [v[0] if v.shape[0] == 1 else v.permute(1, 0, 2, 3) for v in images]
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
    if "frames_is_pad" in sample:
        out["image_is_pad"] = sample["frames_is_pad"]
    if "context" in sample:
        out["context"], out["context_mask"] = sample["context"], sample["context_mask"]
    if "tactile_now" in sample:
        out["tactile_now"] = fit_view(sample["tactile_now"], size, tactile_fit, grey=grey)
        out["tactile_offset"] = sample["tactile_offset"].to(torch.int64)
    return out


class UpstreamDataset(torch.utils.data.Dataset[dict[str, Any]]):
    """A Stage-1/Stage-2 dataset whose items are upstream dicts (:func:`to_upstream` in the worker).

    Args:
        dataset: A :class:`Stage1Dataset` or :class:`Stage2Dataset`.
        **options: :func:`to_upstream`'s keyword options (``image_size``, ``tactile_fit``, ``views``).
    """

    def __init__(self, dataset: torch.utils.data.Dataset[dict[str, Any]], **options: Any) -> None:
        self.dataset = dataset
        self.options = options

    def __len__(self) -> int:
        return len(self.dataset)  # type: ignore[arg-type]

    def __getitem__(self, i: int) -> dict[str, Any]:
        return to_upstream(self.dataset[i], **self.options)

    def set_epoch(self, epoch: int) -> None:
        """Forward the epoch to the wrapped dataset (Stage 2 draws its offsets per epoch)."""
        getattr(self.dataset, "set_epoch", lambda e: None)(epoch)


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
