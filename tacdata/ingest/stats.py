"""Per-episode video statistics computed as LeRobot computes them, from frames as they pass."""

from __future__ import annotations

import numpy as np

__all__ = ["VideoStats"]


class VideoStats:
    """Collect LeRobot's sample of an episode's frames and reduce it to per-channel stats.

    LeRobot samples ``sample_indices(T)`` frames, downsamples each to about 150 px
    (``auto_downsample_height_width``) and reduces over frames and pixels, normalised to
    ``[0, 1]`` with shape ``(3, 1, 1)``. Only the sampled, downsampled frames are kept.
    """

    def __init__(self, frames: int) -> None:
        from lerobot.datasets.compute_stats import sample_indices

        self._wanted = {int(i): k for k, i in enumerate(sample_indices(frames))} if frames else {}
        self._samples: np.ndarray | None = None
        self.shape: tuple[int, int] = (0, 0)

    def add(self, t: int, image: np.ndarray) -> None:
        """Offer frame ``t`` (``(H, W, 3)`` uint8); kept only when LeRobot would sample it."""
        if not self.shape[0]:
            self.shape = (int(image.shape[0]), int(image.shape[1]))
        slot = self._wanted.get(t)
        if slot is None:
            return
        from lerobot.datasets.compute_stats import auto_downsample_height_width

        chw = auto_downsample_height_width(np.ascontiguousarray(image.transpose(2, 0, 1)))
        if self._samples is None:
            self._samples = np.empty((len(self._wanted), *chw.shape), dtype=np.uint8)
        self._samples[slot] = chw

    def finish(self) -> dict[str, np.ndarray]:
        """LeRobot's ``compute_episode_stats`` entry for this video feature."""
        from lerobot.datasets.compute_stats import DEFAULT_QUANTILES, get_feature_stats

        if self._samples is None:
            return {}
        stats = get_feature_stats(
            self._samples, axis=(0, 2, 3), keepdims=True, quantile_list=DEFAULT_QUANTILES
        )
        return {k: v if k == "count" else np.squeeze(v / 255.0, axis=0) for k, v in stats.items()}
