"""Demo stage: one Stage-1 and one Stage-2 batch through an upstream-shaped TacPAC consumer.

The consumer does what upstream's model does with a list of loader dicts: stack the views into
one tensor (they share one size), normalise RGB views as ``x / 255 * 2 - 1`` unless flagged
tactile, clamp tactile views to [-1, 1], and tile ``tactile_now`` into the tactile canvas
(views stretched to 128x128, two per column).

    .venv/bin/python scripts/demo_train.py DATASET
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import torch
from torch.nn import functional
from torch.utils.data import DataLoader, Subset

from tacdata.train import Stage1Dataset, Stage2Dataset, UpstreamDataset, canvas_token_geometry


def consume(examples: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    """Upstream's model-side preparation of a batch: views ``[B, V, 3, T, H, W]`` in [-1, 1]."""
    images = torch.stack([torch.stack(list(ex["image"])) for ex in examples])
    if images.ndim == 5:  # one current frame per view
        images = images.unsqueeze(3)
    is_tac = torch.stack([ex["image_is_tactile"] for ex in examples])
    x = images.float()
    rgb = (x / 255.0 if x.max() > 2.0 else x) * 2.0 - 1.0
    out = {
        "views": torch.where(is_tac[:, :, None, None, None, None], x.clamp(-1.0, 1.0), rgb),
        "is_tac": is_tac,
    }
    if "tactile_now" in examples[0]:
        now = torch.stack([ex["tactile_now"] for ex in examples]).float().clamp(-1.0, 1.0)
        b, k, v, c, h, w = now.shape
        small = functional.interpolate(now.reshape(-1, c, h, w), size=(128, 128), mode="bilinear")
        small = small.reshape(b, k, v, c, 128, 128)
        out["tactile_canvas"] = torch.cat(
            [torch.cat([small[:, :, i], small[:, :, i + 1]], dim=-2) for i in range(0, v - 1, 2)], dim=-1
        )
    return out


def _as_list(batch: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return batch


def main(root: Path) -> None:
    stage1 = Stage1Dataset(root, progress=False)
    stage2 = Stage2Dataset(root, index=stage1.index, stats=stage1.stats, clip="current")
    print(f"  Stage1Dataset: {len(stage1)} samples; Stage2Dataset: {len(stage2)} samples (tactile: stress)")
    first = stage1.index.episodes[stage1.episodes[0]]
    picks = [0, int(0.45 * first.length)]  # the episode's start (at rest) and its middle (a hold)
    for name, ds in (("stage 1", stage1), ("stage 2", stage2)):
        loader = DataLoader(
            Subset(UpstreamDataset(ds), picks), batch_size=2, num_workers=2, collate_fn=_as_list
        )
        batch = next(iter(loader))
        out = consume(batch)
        views, is_tac = out["views"], out["is_tac"]
        tactile = views[:, is_tac[0]]
        print(
            f"  {name}: views {tuple(views.shape)}, tactile flags {is_tac[0].tolist()}, tactile values "
            f"{tactile.min():.2f}..{tactile.max():.2f} (mean {tactile.mean():.2f}), visual "
            f"{views[:, ~is_tac[0]].min():.2f}..{views[:, ~is_tac[0]].max():.2f}"
            + (f", tactile canvas {tuple(out['tactile_canvas'].shape)}" if "tactile_canvas" in out else "")
        )
    geometry = canvas_token_geometry(stage1.layout)  # type: ignore[arg-type]
    print(
        f"  canvas token geometry: {geometry.latent_frames} latent frames of {geometry.rows}x{geometry.cols} "
        f"tokens; tactile token columns from {geometry.seam_col}, "
        f"{len(geometry.tactile_indices)} tactile token indices"
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
