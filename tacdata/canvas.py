"""The shared visuo-tactile canvas: a declarative tile layout and the code that fills it.

One video frame per control step holds every view (docs/design.md). Visual views are resized,
aspect preserved, to *cover* their tile and centre-cropped; tactile views are *stretched*
to theirs (a tactile image is a whole sensor readout, nothing may be cropped away). The
layout is data: it is stored with each dataset (:mod:`tacdata.dataset.format`) so the training side
can crop tiles back out and locate tactile tokens.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.errors import SchemaError
from tacdata.video.scale import resize_image

__all__ = [
    "SEAM_ALIGN",
    "CanvasLayout",
    "Fit",
    "Tile",
    "TileKind",
    "compose",
    "crop_tile",
    "fit_image",
    "load_layout",
    "scaled_size",
]

#: Upstream encodes visual and tactile parts in separate VAE passes split at the seam, which
#: must sit on a 32-pixel boundary (VAE stride 16 x DiT patch 2).
SEAM_ALIGN = 32


class TileKind(enum.StrEnum):
    """What a tile shows."""

    VISUAL = "visual"
    TACTILE = "tactile"


class Fit(enum.StrEnum):
    """How a source image is fitted into its tile."""

    CROP = "crop"  # aspect-preserving resize to cover the tile, then centre crop
    STRETCH = "stretch"  # resize to the tile, aspect not preserved


@dataclass(frozen=True)
class Tile:
    """One view on the canvas, in pixels (``x``, ``y`` top-left; ``w``, ``h`` size)."""

    name: str
    kind: TileKind
    x: int
    y: int
    w: int
    h: int
    fit: Fit
    source: str

    def fits(self, width: int, height: int) -> bool:
        """Whether the tile has a positive size and lies inside a ``width`` x ``height`` canvas."""
        return (
            self.w > 0
            and self.h > 0
            and self.x >= 0
            and self.y >= 0
            and self.x + self.w <= width
            and self.y + self.h <= height
        )

    def overlaps(self, other: Tile) -> bool:
        """Whether the two tiles share a pixel."""
        return (
            self.x < other.x + other.w
            and other.x < self.x + self.w
            and self.y < other.y + other.h
            and other.y < self.y + self.h
        )

    def scaled_size(self, src_w: int, src_h: int) -> tuple[int, int]:
        """``(width, height)`` a ``src_w`` x ``src_h`` image is resized to before it is cropped.

        The tile itself for a stretch fit; for a crop fit the smallest aspect-preserving size
        that covers the tile (the centre crop of that is the tile). Decoders that scale while
        converting take this size, so that :func:`fit_image` only has to crop.
        """
        return scaled_size(src_w, src_h, self.w, self.h, self.fit)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind.value,
            "x": self.x,
            "y": self.y,
            "w": self.w,
            "h": self.h,
            "fit": self.fit.value,
            "source": self.source,
        }


@dataclass(frozen=True)
class CanvasLayout:
    """A canvas of ``height`` x ``width`` pixels and the tiles on it."""

    height: int
    width: int
    tiles: tuple[Tile, ...]

    @classmethod
    def tiled(
        cls,
        visual: Sequence[str],
        tactile: Sequence[str],
        *,
        view_size: int = 256,
        tactile_size: int = 128,
        names: Mapping[str, str] | None = None,
    ) -> CanvasLayout:
        """The docs/design.md layout: visual views left to right, tactile columns after them.

        Tactile views stack in columns of ``view_size // tactile_size`` tiles, the first
        (left) sensor on top. With two visual and two tactile views at the defaults this is the
        256x640 canvas.

        Args:
            visual: Source stream names of the visual views, left to right.
            tactile: Source stream names of the tactile views, top to bottom.
            view_size: Side of each visual tile (and the canvas height).
            tactile_size: Side of each tactile tile.
            names: Optional tile name per source stream (defaults to the stream name).
        """
        if tactile_size > view_size or view_size % tactile_size:
            raise SchemaError(
                f"tactile tile size {tactile_size} must divide the view size {view_size}",
                stream="canvas",
            )
        names = dict(names or {})
        tiles: list[Tile] = []
        for i, src in enumerate(visual):
            tiles.append(
                Tile(
                    names.get(src, src),
                    TileKind.VISUAL,
                    i * view_size,
                    0,
                    view_size,
                    view_size,
                    Fit.CROP,
                    src,
                )
            )
        per_col = view_size // tactile_size
        x0 = len(visual) * view_size
        for j, src in enumerate(tactile):
            col, row = divmod(j, per_col)
            tiles.append(
                Tile(
                    names.get(src, src),
                    TileKind.TACTILE,
                    x0 + col * tactile_size,
                    row * tactile_size,
                    tactile_size,
                    tactile_size,
                    Fit.STRETCH,
                    src,
                )
            )
        cols = -(-len(tactile) // per_col)
        layout = cls(height=view_size, width=x0 + cols * tactile_size, tiles=tuple(tiles))
        layout.validate()
        return layout

    @property
    def seam_x(self) -> int:
        """First pixel column of the tactile part (the modality seam); canvas width if none."""
        xs = [t.x for t in self.tiles if t.kind is TileKind.TACTILE]
        return min(xs) if xs else self.width

    def tile(self, name: str) -> Tile:
        """Look a tile up by name (or by source stream)."""
        for t in self.tiles:
            if name in (t.name, t.source):
                return t
        raise SchemaError(
            f"no tile named {name!r}; tiles: {', '.join(t.name for t in self.tiles)}", stream="canvas"
        )

    def of_kind(self, kind: TileKind) -> list[Tile]:
        """Tiles of one kind, in layout order."""
        return [t for t in self.tiles if t.kind is kind]

    def validate(self) -> None:
        """Check tiles lie inside the canvas, do not overlap, and the seam is aligned.

        Raises:
            SchemaError: Naming the tile and what is wrong with it.
        """
        if self.height <= 0 or self.width <= 0:
            raise SchemaError(f"canvas size {self.height}x{self.width} must be positive", stream="canvas")
        mask = np.zeros((self.height, self.width), dtype=bool)
        seen: set[str] = set()
        for t in self.tiles:
            if t.name in seen:
                raise SchemaError(f"duplicate tile name {t.name!r}", stream="canvas")
            seen.add(t.name)
            if not t.fits(self.width, self.height):
                raise SchemaError(
                    f"tile {t.name!r} at x={t.x}, y={t.y}, {t.w}x{t.h} does not fit the "
                    f"{self.width}x{self.height} canvas",
                    stream="canvas",
                )
            if mask[t.y : t.y + t.h, t.x : t.x + t.w].any():
                raise SchemaError(f"tile {t.name!r} overlaps another tile", stream="canvas")
            mask[t.y : t.y + t.h, t.x : t.x + t.w] = True
        tactile = self.of_kind(TileKind.TACTILE)
        if tactile and any(
            t.x < self.seam_x for t in self.of_kind(TileKind.VISUAL) if t.x + t.w > self.seam_x
        ):
            raise SchemaError("visual tiles must lie left of every tactile tile", stream="canvas")
        if tactile and self.seam_x % SEAM_ALIGN:
            raise SchemaError(
                f"modality seam at x={self.seam_x} is not on a {SEAM_ALIGN}-pixel boundary",
                stream="canvas",
            )

    def to_dict(self) -> dict[str, Any]:
        return {
            "height": self.height,
            "width": self.width,
            "seam_x": self.seam_x,
            "tiles": [t.to_dict() for t in self.tiles],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CanvasLayout:
        try:
            tiles = tuple(
                Tile(
                    name=str(t["name"]),
                    kind=TileKind(t["kind"]),
                    x=int(t["x"]),
                    y=int(t["y"]),
                    w=int(t["w"]),
                    h=int(t["h"]),
                    fit=Fit(t["fit"]),
                    source=str(t.get("source", t["name"])),
                )
                for t in data["tiles"]
            )
            layout = cls(height=int(data["height"]), width=int(data["width"]), tiles=tiles)
        except (KeyError, TypeError, ValueError) as exc:
            raise SchemaError(f"invalid canvas layout ({exc!r})", stream="canvas") from exc
        layout.validate()
        return layout


def scaled_size(src_w: int, src_h: int, w: int, h: int, fit: Fit) -> tuple[int, int]:
    """``(width, height)`` a source image is resized to when fitted into ``w`` x ``h``."""
    if fit is Fit.STRETCH:
        return w, h
    scale = max(w / src_w, h / src_h)
    return max(w, round(src_w * scale)), max(h, round(src_h * scale))


def fit_image(image: np.ndarray, w: int, h: int, fit: Fit) -> np.ndarray:
    """Fit an ``(H, W, 3)`` uint8 image into ``w`` x ``h`` by cover-and-crop or stretch.

    An image that already has the scaled size (a decoder scaled it, see
    :meth:`Tile.scaled_size`) is only cropped.
    """
    src_h, src_w = image.shape[:2]
    rw, rh = scaled_size(src_w, src_h, w, h, fit)
    resized = resize_image(image, (rw, rh))
    x0, y0 = (rw - w) // 2, (rh - h) // 2
    return resized[y0 : y0 + h, x0 : x0 + w]


def compose(
    layout: CanvasLayout, images: Mapping[str, np.ndarray], *, out: np.ndarray | None = None
) -> np.ndarray:
    """Tile source images (keyed by tile source stream) onto a new ``(H, W, 3)`` uint8 canvas.

    Pass ``out`` to reuse a buffer across frames (no per-frame allocation).
    """
    canvas = out if out is not None else np.zeros((layout.height, layout.width, 3), dtype=np.uint8)
    for t in layout.tiles:
        try:
            image = images[t.source]
        except KeyError:
            raise SchemaError(
                f"no image for tile {t.name!r} (source stream {t.source!r})", stream=t.source
            ) from None
        canvas[t.y : t.y + t.h, t.x : t.x + t.w] = fit_image(image, t.w, t.h, t.fit)
    return canvas


def crop_tile(canvas: np.ndarray, tile: Tile) -> np.ndarray:
    """Cut one tile back out of a canvas frame (``(..., H, W, C)`` layout)."""
    return canvas[..., tile.y : tile.y + tile.h, tile.x : tile.x + tile.w, :]


def load_layout(dataset_root: Path) -> CanvasLayout:
    """The canvas layout stored with a tacdata dataset (:meth:`TacdataDataset.require_layout`).

    Raises:
        DatasetError: No dataset at ``dataset_root``, or one without a canvas layout.
    """
    from tacdata.dataset.reader import TacdataDataset

    return TacdataDataset.open(Path(dataset_root)).require_layout()
