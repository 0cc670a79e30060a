"""Demo stage: draw Stage 1 and Stage 2 TacPAC samples from the demo dataset."""

from __future__ import annotations

import sys
from pathlib import Path

from tacdata.train import Stage1Dataset, Stage2Dataset, canvas_token_geometry, to_upstream


def main(root: Path) -> None:
    """Print the shapes of one upstream-format sample of each stage and the token geometry."""
    stage1 = Stage1Dataset(root, progress=False)
    stage2 = Stage2Dataset(root, progress=False)
    print(f"  Stage1Dataset: {len(stage1)} samples; Stage2Dataset: {len(stage2)} samples")
    for name, ds in (("stage 1", stage1), ("stage 2", stage2)):
        sample = to_upstream(ds[len(ds) // 2])
        shapes = {k: tuple(v.shape) if hasattr(v, "shape") else type(v).__name__ for k, v in sample.items()}
        shapes["image"] = [tuple(v.shape) for v in sample["image"]]
        print(f"  {name} upstream sample: {shapes}")
    geometry = canvas_token_geometry(stage1.index.layout)
    print(
        f"  canvas token geometry: {geometry.latent_frames} latent frames of {geometry.rows}x{geometry.cols} "
        f"tokens; tactile token columns from {geometry.seam_col}, "
        f"{len(geometry.tactile_indices)} tactile token indices"
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
