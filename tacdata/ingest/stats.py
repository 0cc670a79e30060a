"""Per-episode video statistics as LeRobot computes them, from frames as they pass.

LeRobot samples ``sample_indices(T)`` frames, downsamples each to about 150 px
(``auto_downsample_height_width``) and reduces over frames and pixels, normalised to
``[0, 1]`` with shape ``(3, 1, 1)``. Workers only keep that sample (no lerobot import, which
costs seconds per process); the writer reduces it with LeRobot's own ``get_feature_stats``.
The two sampling helpers are mirrored here and tested against LeRobot's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["VideoSampler", "reduce_video_stats", "sample_indices"]


def _estimate_num_samples(
    n: int, min_samples: int = 100, max_samples: int = 10_000, power: float = 0.75
) -> int:
    if n < min_samples:
        min_samples = n
    return max(min_samples, min(int(n**power), max_samples))


def sample_indices(n: int) -> list[int]:
    """Frames LeRobot samples for the stats of an ``n``-frame episode."""
    indices: list[int] = np.round(np.linspace(0, n - 1, _estimate_num_samples(n))).astype(int).tolist()
    return indices


def _downsample(chw: np.ndarray, target: int = 150, threshold: int = 300) -> np.ndarray:
    _, h, w = chw.shape
    if max(w, h) < threshold:
        return chw
    factor = int(w / target) if w > h else int(h / target)
    return chw[:, ::factor, ::factor]


class VideoSampler:
    """Keep LeRobot's stats sample of an episode's frames (``(S, 3, h, w)`` uint8)."""

    def __init__(self, frames: int) -> None:
        self._wanted = {i: k for k, i in enumerate(sample_indices(frames))} if frames else {}
        self.samples: np.ndarray | None = None
        self.shape: tuple[int, int] = (0, 0)

    def add(self, t: int, image: np.ndarray) -> None:
        """Offer frame ``t`` (``(H, W, 3)`` uint8); kept only when LeRobot would sample it."""
        if not self.shape[0]:
            self.shape = (int(image.shape[0]), int(image.shape[1]))
        slot = self._wanted.get(t)
        if slot is None:
            return
        chw = _downsample(image.transpose(2, 0, 1))
        if self.samples is None:
            self.samples = np.empty((len(self._wanted), *chw.shape), dtype=np.uint8)
        self.samples[slot] = chw

    def save(self, path: Path) -> Path:
        """Write the sample as ``.npy``."""
        np.save(path, self.samples if self.samples is not None else np.zeros((0, 3, 1, 1), np.uint8))
        return path


def reduce_video_stats(samples: np.ndarray) -> dict[str, np.ndarray]:
    """LeRobot's ``compute_episode_stats`` entry for a video feature, from its sample."""
    from tacdata.dataset.lerobot import feature_stats

    stats = feature_stats(samples, axis=(0, 2, 3), keepdims=True, quantiles=True)
    return {k: v if k == "count" else np.squeeze(v / 255.0, axis=0) for k, v in stats.items()}
