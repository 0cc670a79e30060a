"""Where a training sample looks in time: frame offsets, the action horizon and padding."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacdata.errors import SchemaError

__all__ = ["ChunkSpec", "clip_window"]


@dataclass(frozen=True)
class ChunkSpec:
    """The Stage-1 window at chunk origin ``t`` (docs/design.md, "Training samples").

    Attributes:
        frames: Video frames per sample, at ``t + frame_stride * i`` for ``i < frames``.
        frame_stride: Control steps between sampled video frames.
        action_horizon: Action steps per chunk (``H``), ``t .. t + H - 1``.
        vae_temporal_stride: The VAE's temporal stride (the first frame is encoded alone).
    """

    frames: int = 13
    frame_stride: int = 4
    action_horizon: int = 48
    vae_temporal_stride: int = 4

    def __post_init__(self) -> None:
        st = self.vae_temporal_stride
        if self.frames < 2 or self.frame_stride < 1 or self.action_horizon < 1 or st < 1:
            raise SchemaError(
                f"chunk spec needs frames >= 2 and positive stride and horizon, got {self}", stream="chunk"
            )
        if (self.frames - 1) % st:
            raise SchemaError(
                f"frames={self.frames} must be 1 + k*{st} for a VAE of temporal stride {st}", stream="chunk"
            )
        expected = (self.latent_frames - 1) * st * self.frame_stride
        if self.action_horizon != expected:
            raise SchemaError(
                f"action_horizon={self.action_horizon} must equal (latent_frames - 1) * {st} * "
                f"frame_stride = {expected} so the future latent frames cover the chunk exactly",
                stream="chunk",
            )

    @property
    def latent_frames(self) -> int:
        """Latent frames of one clip (``1 + (frames - 1) // vae_temporal_stride``)."""
        return 1 + (self.frames - 1) // self.vae_temporal_stride

    @property
    def frame_offsets(self) -> np.ndarray:
        """Offsets in control steps of the sampled frames from the chunk origin."""
        return np.arange(self.frames, dtype=np.int64) * self.frame_stride

    def to_dict(self) -> dict[str, int]:
        return {
            "frames": self.frames,
            "frame_stride": self.frame_stride,
            "action_horizon": self.action_horizon,
            "vae_temporal_stride": self.vae_temporal_stride,
        }


def clip_window(t: int, offsets: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Episode frame indices ``t + offsets`` clipped to ``[0, length)`` and their padding mask."""
    raw = t + offsets
    return np.clip(raw, 0, length - 1), raw >= length
