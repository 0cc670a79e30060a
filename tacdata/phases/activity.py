"""Tactile activity ``c_t`` and keyframe drops, reduced from frames as they are decoded.

Only the last ``lag`` images of a view are ever held, so memory does not grow with episode
length; what is kept per frame is one float and one keyframe flag per view.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from tacdata.errors import DecodeError, SourceError
from tacdata.sources.base import Frame

__all__ = ["Activity", "ViewActivity", "combine_views", "frame_difference", "view_activity"]


@dataclass(frozen=True)
class ViewActivity:
    """Lag-``k`` differences of one tactile view, one value per decoded frame.

    Attributes:
        stream: The view's stream name.
        diff: ``(F,)`` float64 ``d_t = mean |I_t - I_{t-k}|`` over pixels and channels (8-bit
            units), NaN for ``t < k``.
        keyframe: ``(F,)`` bool codec keyframe flags read from the decoded frames.
        height: Frame height in pixels.
        width: Frame width in pixels.
    """

    stream: str
    diff: np.ndarray
    keyframe: np.ndarray
    height: int
    width: int

    @property
    def frames(self) -> int:
        """Number of decoded frames."""
        return len(self.diff)


@dataclass(frozen=True)
class Activity:
    """Activity of an episode on its analysed length ``N`` (views and numeric data truncated).

    Attributes:
        c_t: ``(N,)`` float64 mean over views of ``d_t``; NaN for ``t < k``.
        candidate: ``(N,)`` bool, ``t >= k``.
        dropped: ``(N,)`` bool candidates dropped because a view has a keyframe in ``[t-k, t]``.
        kept: ``(N,)`` bool candidates that remain (all candidates when drops are disabled).
        keyframes: Keyframe indices of each view within the first ``N`` frames.
        view_frames: Decoded frame count of each view (before truncation).
    """

    c_t: np.ndarray
    candidate: np.ndarray
    dropped: np.ndarray
    kept: np.ndarray
    keyframes: dict[str, list[int]]
    view_frames: dict[str, int]

    @property
    def frames(self) -> int:
        """Analysed length ``N`` in frames."""
        return len(self.c_t)


def frame_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of two images over pixels and channels (8-bit units).

    For uint8 images the sum is exact (integer accumulation), so the result equals the float
    computation ``mean(|float(a) - float(b)|)`` up to the final division.
    """
    if a.dtype == np.uint8 and b.dtype == np.uint8:
        return float(cv2.norm(a, b, cv2.NORM_L1)) / a.size
    return float(np.abs(a.astype(np.float64) - b.astype(np.float64)).mean())


def view_activity(
    frames: Iterable[Frame], *, lag: int, stream: str, episode: str | None = None
) -> ViewActivity:
    """Reduce a stream of decoded frames to ``d_t`` and keyframe flags, holding ``lag`` images.

    Raises:
        DecodeError: The frame size changes inside the stream.
    """
    ring: deque[np.ndarray] = deque(maxlen=lag)
    diff: list[float] = []
    key: list[bool] = []
    shape: tuple[int, ...] | None = None
    for frame in frames:
        image = frame.image
        if shape is None:
            shape = image.shape
        elif image.shape != shape:
            raise DecodeError(
                f"frame {len(diff)} is {image.shape[1]}x{image.shape[0]} but the stream started at "
                f"{shape[1]}x{shape[0]}; tactile views must keep one resolution",
                episode=episode,
                stream=stream,
            )
        diff.append(frame_difference(image, ring[0]) if len(ring) == lag else float("nan"))
        key.append(bool(frame.keyframe))
        ring.append(image)
    height, width = (shape[0], shape[1]) if shape is not None else (0, 0)
    return ViewActivity(
        stream=stream,
        diff=np.asarray(diff, dtype=np.float64),
        keyframe=np.asarray(key, dtype=bool),
        height=height,
        width=width,
    )


def combine_views(
    views: Sequence[ViewActivity],
    *,
    numeric_frames: int,
    lag: int,
    drop_keyframes: bool = True,
    episode: str | None = None,
) -> Activity:
    """Truncate views to the shortest and to the numeric length, average them, mark drops.

    Raises:
        SourceError: No tactile view was given.
    """
    if not views:
        raise SourceError("no tactile views to analyse; name them in the schema's views", episode=episode)
    n = min(numeric_frames, *(v.frames for v in views))
    c_t = np.mean(np.stack([v.diff[:n] for v in views]), axis=0) if n > 0 else np.zeros(0)
    key = np.zeros(n, dtype=bool)
    for v in views:
        key |= v.keyframe[:n]
    t = np.arange(n)
    candidate = t >= lag
    # keyframe anywhere in [t-k, t]: count keyframes in the window from a cumulative sum
    cs = np.concatenate([[0], np.cumsum(key)])
    in_window = cs[t + 1] - cs[np.maximum(t - lag, 0)] > 0
    dropped = candidate & in_window if drop_keyframes else np.zeros(n, dtype=bool)
    return Activity(
        c_t=c_t,
        candidate=candidate,
        dropped=dropped,
        kept=candidate & ~dropped,
        keyframes={v.stream: [int(i) for i in np.flatnonzero(v.keyframe[:n])] for v in views},
        view_frames={v.stream: v.frames for v in views},
    )
