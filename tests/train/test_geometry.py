"""Token geometry of the canvas: the hand-computed 256x640 list and every alignment error."""

from __future__ import annotations

import numpy as np
import pytest

from tacdata.canvas import CanvasLayout, Fit, Tile, TileKind
from tacdata.errors import SchemaError
from tacdata.train import canvas_token_geometry

VIS = ["third_view", "left_wrist_view"]
TAC = ["left_wrist_left_tactile", "left_wrist_right_tactile"]


def test_default_canvas_tokens_match_hand_computed_list() -> None:
    geo = canvas_token_geometry(CanvasLayout.tiled(VIS, TAC))
    assert (geo.latent_frames, geo.token_frames, geo.rows, geo.cols) == (4, 4, 8, 20)
    assert geo.tokens_per_frame == 160 and geo.num_tokens == 640 and geo.seam_col == 16
    # By hand: tactile tokens are columns 16-19 of every row of every latent frame.
    tactile = [f * 160 + row * 20 + col for f in range(4) for row in range(8) for col in (16, 17, 18, 19)]
    visual = [f * 160 + row * 20 + col for f in range(4) for row in range(8) for col in range(16)]
    assert geo.tactile_indices.tolist() == tactile
    assert geo.visual_indices.tolist() == visual
    assert len(geo.tactile_indices) // 4 == 32  # 32 tactile tokens per latent frame
    # Left sensor on top: rows 0-3, right sensor rows 4-7.
    left = [f * 160 + row * 20 + col for f in range(4) for row in range(4) for col in (16, 17, 18, 19)]
    assert geo.tile_tokens["left_wrist_left_tactile"].tolist() == left
    first_view = [row * 20 + col for row in range(8) for col in range(8)]
    assert geo.tile_tokens["third_view"][:64].tolist() == first_view
    mask = geo.kind_mask(TileKind.TACTILE)
    assert mask.sum() == 128 and mask[16] and not mask[15]


def test_frames_and_patch_change_the_grid() -> None:
    geo = canvas_token_geometry(CanvasLayout.tiled(VIS, TAC), frames=17, patch=(1, 1, 1))
    assert (geo.latent_frames, geo.rows, geo.cols, geo.token_px) == (5, 16, 40, (16, 16))
    assert geo.tactile_indices[:4].tolist() == [32, 33, 34, 35]
    assert len(geo.tactile_indices) == 5 * 16 * 8


def test_frames_not_one_plus_multiple_of_stride() -> None:
    with pytest.raises(SchemaError, match=r"frames=12 must be 1 \+ k\*4"):
        canvas_token_geometry(CanvasLayout.tiled(VIS, TAC), frames=12)


def test_latent_frames_not_divisible_by_temporal_patch() -> None:
    with pytest.raises(SchemaError, match="4 latent frames are not divisible by the temporal patch 3"):
        canvas_token_geometry(CanvasLayout.tiled(VIS, TAC), patch=(3, 2, 2))


def test_bad_stride_values() -> None:
    with pytest.raises(SchemaError, match="vae_stride must be three positive integers"):
        canvas_token_geometry(CanvasLayout.tiled(VIS, TAC), vae_stride=(4, 16))


def test_canvas_not_multiple_of_token() -> None:
    layout = CanvasLayout.tiled(["a"], ["b", "c"], view_size=96, tactile_size=48)
    with pytest.raises(SchemaError, match=r"canvas 96x144 is not a multiple of the 32x32-pixel token"):
        canvas_token_geometry(layout)


def test_seam_not_on_token_boundary() -> None:
    tiles = (
        Tile("v", TileKind.VISUAL, 0, 0, 288, 256, Fit.CROP, "v"),
        Tile("t", TileKind.TACTILE, 288, 0, 128, 128, Fit.STRETCH, "t"),
    )
    layout = CanvasLayout(height=256, width=448, tiles=tiles)
    layout.validate()  # a 32-pixel seam is a valid canvas ...
    with pytest.raises(SchemaError, match="modality seam at x=288 is not on a 64-pixel token boundary"):
        canvas_token_geometry(layout, patch=(1, 4, 4))  # ... but not for 64-pixel tokens


def test_tile_not_aligned_to_token_grid() -> None:
    tiles = (
        Tile("v", TileKind.VISUAL, 0, 0, 240, 256, Fit.CROP, "v"),
        Tile("t", TileKind.TACTILE, 256, 0, 128, 128, Fit.STRETCH, "t"),
    )
    layout = CanvasLayout(height=256, width=384, tiles=tiles)
    with pytest.raises(SchemaError, match=r"tile 'v' at x=0, y=0, 240x256 is not aligned"):
        canvas_token_geometry(layout)


def test_canvas_without_tactile_tiles() -> None:
    geo = canvas_token_geometry(CanvasLayout.tiled(VIS, []))
    assert geo.cols == 16 and geo.seam_col == 16
    assert geo.tactile_indices.size == 0
    assert np.array_equal(geo.visual_indices, np.arange(geo.num_tokens))
