"""Stage 2 samples (tactile expert): Stage 1 plus execution offsets and the tactile views there.

Per chunk, ``K = 4`` offsets ``m ~ Uniform{0 .. min(H, frames left) - 1}`` come from a
generator seeded by ``(seed, epoch, sample index)``, so a sample is the same whichever worker
draws it. For each offset: the tactile views at ``t + m`` in the dataset's tactile mode
(upstream's stress maps by default; from the canvas tiles or the stored tactile features, see
``tactile_source``), stretched to ``tactile_size``, the executed-prefix mask ``i < m`` and the
loss mask ``i >= m`` on valid rows; the ground-truth chunk is Stage 1's ``actions``. With
``clip="current"`` the clip is only the frame at ``t`` (what upstream's Stage-2 script uses,
``use_future_frames false``). With ``write_back_delay`` the sample also carries ``m + d`` for
replaying the deployment delay.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from tacdata.canvas import Fit, fit_image
from tacdata.errors import DatasetError
from tacdata.train.chunk import clip_window
from tacdata.train.index import EpisodeInfo
from tacdata.train.stage1 import Stage1Dataset, _stack_views
from tacdata.train.views import fit_view

__all__ = ["Stage2Dataset"]


class Stage2Dataset(Stage1Dataset):
    """Stage-2 training samples: Stage 1's plus ``K`` offsets and the tactile views at them.

    Args:
        root: Dataset folder (made by ``tacdata ingest``, or any LeRobot v3.0 dataset with
            ``visual_keys``/``tactile_keys``).
        offsets_per_chunk: ``K``, offsets drawn per chunk.
        seed: Seed of the offset draws.
        tactile_source: ``"canvas"`` (default), ``"features"``, or ``"auto"`` (features when
            the dataset stores them); see :class:`Stage1Dataset`.
        tactile_size: ``(height, width)`` ``tactile_now`` views are stretched to, or ``None``
            to keep the size of the pixels the transform saw.
        clip: ``"full"`` (the 13-frame clip, default) or ``"current"`` (only the frame at ``t``).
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
        tactile_source: Literal["auto", "features", "canvas"] = "canvas",
        tactile_size: tuple[int, int] | None = (128, 128),
        clip: Literal["full", "current"] = "full",
        write_back_delay: int | Sequence[int] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            root, tactile_source="canvas" if tactile_source == "auto" else tactile_source, **kwargs
        )
        if tactile_source == "auto" and self._tactile_features():
            self.tactile_source = "features"
        if offsets_per_chunk < 1:
            raise DatasetError(f"offsets_per_chunk={offsets_per_chunk} must be >= 1")
        if clip not in ("full", "current"):
            raise DatasetError(f"clip={clip!r} must be 'full' or 'current'")
        if not self._tactile_tiles() and self.tactile_source == "canvas":
            raise DatasetError(
                "the canvas layout has no tactile tiles (or the dataset stores no canvas layout); "
                "pass tactile_keys=",
                file=self.index.root,
            )
        self.offsets_per_chunk = offsets_per_chunk
        self.seed = seed
        self.clip = clip
        self.tactile_size = None if tactile_size is None else (int(tactile_size[0]), int(tactile_size[1]))
        self._delays = self._check_delays(write_back_delay)
        self.tactile_keys = tuple(self._tactile_features()) if self.tactile_source == "features" else ()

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
        if self.clip == "current":
            rows, pad = np.array([t], dtype=np.int64), np.zeros(1, dtype=bool)
        else:
            rows, pad = clip_window(t, self.spec.frame_offsets, ep.length)
        now = t + m
        both = np.concatenate([rows, now])
        canvas_both = None
        if self.tactile_source == "canvas":  # one decode pass for the clip and the offsets
            canvas_both = self.canvas(ep, both)
            canvas = canvas_both[: len(rows)]
        else:
            canvas = self.canvas(ep, rows)
        if self._clip_views_wanted():
            # One transform pass over the clip and the offsets: an offset that is a multiple of
            # the stride lands on a clip frame, whose maps (or stored views) are made once.
            stack = self.tactile_stack(ep, both, canvas_both)
            self._add_clip(sample, ep, rows, canvas, stack=stack[: len(rows)])
            now_stack = stack[len(rows) :]
        else:
            self._add_clip(sample, ep, rows, canvas)
            now_stack = self.tactile_stack(ep, now, None if canvas_both is None else canvas_both[len(rows) :])
        sample["tactile_now"] = self._fit_now(_stack_views(now_stack))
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

    def _fit_now(self, views: torch.Tensor) -> torch.Tensor:
        """``(K, V, C, h, w)`` views stretched to ``tactile_size`` (like the canvas stretches them).

        8-bit views take the canvas's own resize (``fit_image``), so a raw stored view equals
        its canvas tile; maps in [-1, 1] are resized as floats. Stress maps stay one grey
        channel, as Stage 1's ``tactile`` (:func:`to_upstream` repeats them to three).
        """
        if self.tactile_size is None or tuple(views.shape[-2:]) == self.tactile_size:
            return views
        if views.dtype != torch.uint8:
            return fit_view(views, self.tactile_size, Fit.STRETCH)
        h, w = self.tactile_size
        hwc = views.permute(0, 1, 3, 4, 2).numpy()
        out = np.empty((*hwc.shape[:2], h, w, 3), dtype=np.uint8)
        for k in range(hwc.shape[0]):
            for v in range(hwc.shape[1]):
                out[k, v] = fit_image(np.ascontiguousarray(hwc[k, v]), w, h, Fit.STRETCH)
        return torch.from_numpy(out).permute(0, 1, 4, 2, 3)
