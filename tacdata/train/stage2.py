"""Stage 2 samples (tactile expert): Stage 1 plus execution offsets and the tactile views there.

Per chunk, ``K = 4`` offsets ``m ~ Uniform{0 .. min(H, frames left) - 1}`` come from a
generator seeded by ``(seed, epoch, sample index)``, so a sample is the same whichever worker
draws it. For each offset: the tactile views at ``t + m`` (from the stored tactile video
features when present, otherwise cropped from the canvas; 128x128), the executed-prefix mask
``i < m`` and the loss mask ``i >= m`` on valid rows; the ground-truth chunk is Stage 1's
``actions``. With ``write_back_delay`` the sample also carries ``m + d`` for replaying the
deployment delay.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from tacdata.canvas import Fit, TileKind, fit_image
from tacdata.errors import DatasetError
from tacdata.train.chunk import clip_window
from tacdata.train.index import EpisodeInfo
from tacdata.train.stage1 import Stage1Dataset

__all__ = ["Stage2Dataset"]


class Stage2Dataset(Stage1Dataset):
    """Stage-2 training samples: Stage 1's plus ``K`` offsets and the tactile views at them.

    Args:
        root: Dataset folder (made by ``tacdata ingest``).
        offsets_per_chunk: ``K``, offsets drawn per chunk.
        seed: Seed of the offset draws.
        tactile_source: ``"features"`` (stored tactile video features), ``"canvas"`` (crop
            the tactile tiles) or ``"auto"`` (features when the dataset has them).
        tactile_size: ``(height, width)`` of the returned tactile views (stretched to it).
        write_back_delay: ``d`` in control steps, or a list of values to draw ``d`` from
            (e.g. :meth:`WriteBackDelay.replay` over logged latencies); ``None`` for none.
        **kwargs: Everything :class:`Stage1Dataset` takes.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        offsets_per_chunk: int = 4,
        seed: int = 0,
        tactile_source: Literal["auto", "features", "canvas"] = "auto",
        tactile_size: tuple[int, int] = (128, 128),
        write_back_delay: int | Sequence[int] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(root, **kwargs)
        if offsets_per_chunk < 1:
            raise DatasetError(f"offsets_per_chunk={offsets_per_chunk} must be >= 1")
        self.offsets_per_chunk = offsets_per_chunk
        self.seed = seed
        self.tactile_size = (int(tactile_size[0]), int(tactile_size[1]))
        self._delays = self._check_delays(write_back_delay)
        features = self.index.tactile_features()
        layout = self.index.layout
        tiles = layout.of_kind(TileKind.TACTILE) if layout is not None else []
        if tactile_source == "auto":
            tactile_source = "features" if features else "canvas"
        if tactile_source == "features" and not features:
            raise DatasetError(
                "the dataset stores no tactile video features; ingest with view features or use "
                "tactile_source='canvas'",
                file=self.index.root,
            )
        if tactile_source == "canvas" and not tiles:
            raise DatasetError(
                "the canvas layout has no tactile tiles (or the dataset has no meta/tacdata.json)",
                file=self.index.root,
            )
        if tactile_source not in ("features", "canvas"):
            raise DatasetError(f"tactile_source={tactile_source!r} must be auto, features or canvas")
        self.tactile_source = tactile_source
        self.tactile_keys = tuple(f.key for f in features) if tactile_source == "features" else ()
        self._tiles = tuple(tiles)

    @staticmethod
    def _check_delays(delay: int | Sequence[int] | None) -> np.ndarray | None:
        if delay is None:
            return None
        values = np.atleast_1d(np.asarray(delay, dtype=np.int64))
        if values.size == 0 or (values < 0).any():
            raise DatasetError(f"write_back_delay={delay!r} must be one or more integers >= 0")
        return values

    def offsets(self, i: int) -> np.ndarray:
        """The ``K`` execution offsets of sample ``i`` in the current epoch."""
        ep, t = self.locate(i)
        return self._draw(i, ep, t)[0]

    def _draw(self, i: int, ep: EpisodeInfo, t: int) -> tuple[np.ndarray, np.ndarray | None]:
        rng = np.random.default_rng([self.seed, self.epoch, i % len(self)])
        valid = min(self.spec.action_horizon, ep.length - t)
        m = rng.integers(0, valid, size=self.offsets_per_chunk)
        d = None if self._delays is None else rng.choice(self._delays, size=self.offsets_per_chunk)
        return m, d

    def __getitem__(self, i: int) -> dict[str, Any]:
        i = int(i)
        ep, t = self.locate(i)
        m, d = self._draw(i, ep, t)
        sample = self._numeric(ep, t)
        rows, pad = clip_window(t, self.spec.frame_offsets, ep.length)
        now = t + m
        if self.tactile_source == "canvas":
            both = self.frames(ep, self.index.canvas_key, np.concatenate([rows, now]))
            sample["frames"] = both[: len(rows)]
            now_frames = both[len(rows) :]
            views = [now_frames[:, :, tl.y : tl.y + tl.h, tl.x : tl.x + tl.w] for tl in self._tiles]
        else:
            sample["frames"] = self.frames(ep, self.index.canvas_key, rows)
            views = [self.frames(ep, key, now) for key in self.tactile_keys]
        sample["tactile_now"] = self._stack_views(views)
        sample["frames_is_pad"] = torch.from_numpy(pad)
        for key in self.video_keys:
            sample[f"video.{key}"] = self.frames(ep, key, rows)
        steps = np.arange(self.spec.action_horizon)
        executed = steps[None, :] < m[:, None]
        valid = ~sample["actions_is_pad"].numpy()[None, :]
        sample["tactile_offset"] = torch.from_numpy(m.astype(np.int64))
        sample["executed_mask"] = torch.from_numpy(executed)
        sample["loss_mask"] = torch.from_numpy(~executed & valid)
        if d is not None:
            start = np.minimum(m + d, self.spec.action_horizon)
            sample["writeback_offset"] = torch.from_numpy(start.astype(np.int64))
            sample["writeback_mask"] = torch.from_numpy((steps[None, :] >= start[:, None]) & valid)
        return sample

    def _stack_views(self, views: list[torch.Tensor]) -> torch.Tensor:
        """``V`` views ``(K, 3, h, w)`` to ``(K, V, 3, H, W)`` at ``tactile_size``, channels last in memory.

        Views are stretched like the canvas stretches tactile views (``fit_image``). Copies go
        through numpy: a torch copy would wake its OpenMP pool, whose spinning threads slow
        the decoder in the same process.
        """
        h, w = self.tactile_size
        out = np.empty((views[0].shape[0], len(views), h, w, 3), dtype=np.uint8)
        for v, view in enumerate(views):
            hwc = view.permute(0, 2, 3, 1).numpy()
            if hwc.shape[1:3] == (h, w):
                out[:, v] = hwc
            else:
                for k, image in enumerate(hwc):
                    out[k, v] = fit_image(np.ascontiguousarray(image), w, h, Fit.STRETCH)
        return torch.from_numpy(out).permute(0, 1, 4, 2, 3)
