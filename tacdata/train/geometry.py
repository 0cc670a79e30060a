"""Token geometry of the shared canvas: which DiT tokens are visual and which are tactile.

Wan2.2's VAE compresses time by ``vae_stride[0]`` with the first frame alone
(``latent_T = 1 + (T - 1) // 4``) and space by ``vae_stride[1:]``; the DiT then patchifies
latents by ``patch``. A token therefore covers ``vae_stride[1] * patch[1]`` x
``vae_stride[2] * patch[2]`` canvas pixels (32 x 32 by default). Flat token indices are in
``(f, row, col)`` order: ``f * rows * cols + row * cols + col``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tacdata.canvas import CanvasLayout, TileKind
from tacdata.errors import SchemaError

__all__ = ["TokenGeometry", "canvas_token_geometry"]


@dataclass(frozen=True)
class TokenGeometry:
    """Where each tile's tokens sit in the flattened DiT token sequence.

    Attributes:
        frames: Pixel frames per clip (``T``).
        latent_frames: Latent frames after the VAE (``1 + (T - 1) // vae_stride[0]``).
        token_frames: Token frames after temporal patching (``latent_frames // patch[0]``).
        rows: Token rows per token frame.
        cols: Token columns per token frame.
        token_px: ``(height, width)`` in canvas pixels covered by one token.
        seam_col: First token column of the tactile part (``cols`` when there is none).
        tile_tokens: Flat token indices of each tile over all token frames, ascending.
        visual_indices: Flat indices of all visual tokens, ascending.
        tactile_indices: Flat indices of all tactile tokens, ascending.
    """

    frames: int
    latent_frames: int
    token_frames: int
    rows: int
    cols: int
    token_px: tuple[int, int]
    seam_col: int
    tile_tokens: Mapping[str, np.ndarray]
    visual_indices: np.ndarray
    tactile_indices: np.ndarray

    @property
    def tokens_per_frame(self) -> int:
        """Tokens in one token frame (``rows * cols``)."""
        return self.rows * self.cols

    @property
    def num_tokens(self) -> int:
        """Tokens in the whole clip."""
        return self.token_frames * self.tokens_per_frame

    def kind_mask(self, kind: TileKind) -> np.ndarray:
        """Boolean mask over all ``num_tokens`` tokens, true for tokens of ``kind``."""
        mask = np.zeros(self.num_tokens, dtype=bool)
        mask[self.visual_indices if kind is TileKind.VISUAL else self.tactile_indices] = True
        return mask


def canvas_token_geometry(
    layout: CanvasLayout,
    vae_stride: Sequence[int] = (4, 16, 16),
    patch: Sequence[int] = (1, 2, 2),
    frames: int = 13,
) -> TokenGeometry:
    """Token grid of a canvas layout and the flat indices of its visual and tactile tokens.

    Args:
        layout: The canvas layout (``tacdata.canvas.load_layout(dataset_root)``).
        vae_stride: VAE stride ``(t, h, w)``; the first frame is encoded alone.
        patch: DiT patch size ``(t, h, w)`` over latents.
        frames: Pixel frames per clip; must be ``1 + k * vae_stride[0]``.

    Raises:
        SchemaError: The frame count does not fit the temporal stride, or the canvas, a
            tile or the modality seam is not aligned to the token grid.
    """
    st, sh, sw = _triple(vae_stride, "vae_stride")
    pt, ph, pw = _triple(patch, "patch")
    if frames < 1 or (frames - 1) % st:
        raise SchemaError(
            f"frames={frames} must be 1 + k*{st} (the VAE encodes the first frame alone, then "
            f"groups of {st}); use e.g. {1 + st * max(1, (frames - 1) // st)}",
            stream="geometry",
        )
    latent_frames = 1 + (frames - 1) // st
    if latent_frames % pt:
        raise SchemaError(
            f"{latent_frames} latent frames are not divisible by the temporal patch {pt}", stream="geometry"
        )
    tok_h, tok_w = sh * ph, sw * pw
    if layout.height % tok_h or layout.width % tok_w:
        raise SchemaError(
            f"canvas {layout.height}x{layout.width} is not a multiple of the {tok_h}x{tok_w}-pixel "
            "token (VAE stride x patch); resize the canvas",
            stream="geometry",
        )
    rows, cols = layout.height // tok_h, layout.width // tok_w
    has_tactile = bool(layout.of_kind(TileKind.TACTILE))
    if has_tactile and layout.seam_x % tok_w:
        raise SchemaError(
            f"modality seam at x={layout.seam_x} is not on a {tok_w}-pixel token boundary; "
            f"move the tactile columns to a multiple of {tok_w}",
            stream="geometry",
        )
    token_frames = latent_frames // pt
    frame_base = np.arange(token_frames, dtype=np.int64)[:, None] * (rows * cols)
    tile_tokens: dict[str, np.ndarray] = {}
    for tile in layout.tiles:
        if tile.x % tok_w or tile.y % tok_h or tile.w % tok_w or tile.h % tok_h:
            raise SchemaError(
                f"tile {tile.name!r} at x={tile.x}, y={tile.y}, {tile.w}x{tile.h} is not aligned to "
                f"the {tok_h}x{tok_w}-pixel token grid; tile edges must be multiples of {tok_w}",
                stream="geometry",
            )
        r = np.arange(tile.y // tok_h, (tile.y + tile.h) // tok_h)
        c = np.arange(tile.x // tok_w, (tile.x + tile.w) // tok_w)
        cells = (r[:, None] * cols + c[None, :]).ravel()
        tile_tokens[tile.name] = np.sort((frame_base + cells[None, :]).ravel())
    return TokenGeometry(
        frames=frames,
        latent_frames=latent_frames,
        token_frames=token_frames,
        rows=rows,
        cols=cols,
        token_px=(tok_h, tok_w),
        seam_col=layout.seam_x // tok_w if has_tactile else cols,
        tile_tokens=tile_tokens,
        visual_indices=_union(layout, tile_tokens, TileKind.VISUAL),
        tactile_indices=_union(layout, tile_tokens, TileKind.TACTILE),
    )


def _triple(values: Sequence[int], name: str) -> tuple[int, int, int]:
    vals = tuple(int(v) for v in values)
    if len(vals) != 3 or min(vals) < 1:
        raise SchemaError(
            f"{name} must be three positive integers (t, h, w), got {values!r}", stream="geometry"
        )
    return vals[0], vals[1], vals[2]


def _union(layout: CanvasLayout, tile_tokens: Mapping[str, np.ndarray], kind: TileKind) -> np.ndarray:
    parts = [tile_tokens[t.name] for t in layout.of_kind(kind)]
    return np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)
