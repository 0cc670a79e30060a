"""Tactile activity ``c_t`` and keyframe drops, reduced from frames as they are decoded.

Only the last ``max(lags)`` images of a view are ever held, so memory does not grow with
episode length; what is kept per frame is one float per lag, one keyframe flag and one
timestamp per view. Several lags come from the same decode (``--lag 1,5``).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from tacdata.errors import DecodeError, SourceError
from tacdata.sources.base import Frame

__all__ = ["Activity", "ViewActivity", "combine_views", "frame_difference", "is_intra_only", "view_activity"]


@dataclass(frozen=True)
class ViewActivity:
    """Lag-``k`` differences of one tactile view, one value per decoded frame.

    Attributes:
        stream: The view's stream name.
        diffs: Lag ``k`` to ``(F,)`` float64 ``d_t = mean |I_t - I_{t-k}|`` over pixels and
            channels (8-bit units), NaN for ``t < k``; the first key is the primary lag.
        keyframe: ``(F,)`` bool codec keyframe flags read from the decoded frames.
        height: Frame height in pixels.
        width: Frame width in pixels.
        times_ns: ``(F,)`` int64 recorded frame times, or ``None`` when the source has none.
        thumbnails: ``(F, h, w, 3)`` uint8 every frame subsampled on a coarse pixel grid (about
            24 pixels on the short side), when asked for: what the audit compares frames far
            apart with (an imprint at contact), without holding the frames.
    """

    stream: str
    diffs: dict[int, np.ndarray]
    keyframe: np.ndarray
    height: int
    width: int
    times_ns: np.ndarray | None = None
    thumbnails: np.ndarray | None = None

    @property
    def diff(self) -> np.ndarray:
        """``d_t`` at the primary (first) lag."""
        return next(iter(self.diffs.values()))

    @property
    def frames(self) -> int:
        """Number of decoded frames."""
        return len(self.keyframe)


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
        intra_only: Views whose every frame is a keyframe (uncompressed or intra-only
            streams): there is no inter-frame prediction, so no keyframe artifact, and their
            keyframes drop nothing.
    """

    c_t: np.ndarray
    candidate: np.ndarray
    dropped: np.ndarray
    kept: np.ndarray
    keyframes: dict[str, list[int]]
    view_frames: dict[str, int]
    intra_only: tuple[str, ...] = ()

    @property
    def frames(self) -> int:
        """Analysed length ``N`` in frames."""
        return len(self.c_t)


#: Pixels on the short side of a thumbnail (a strided subsample: no filtering cost).
THUMBNAIL_SIDE = 24


def frame_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of two images over pixels and channels (8-bit units).

    For uint8 images the sum is exact (integer accumulation), so the result equals the float
    computation ``mean(|float(a) - float(b)|)`` up to the final division.
    """
    if a.dtype == np.uint8 and b.dtype == np.uint8:
        return float(cv2.norm(a, b, cv2.NORM_L1)) / a.size
    return float(np.abs(a.astype(np.float64) - b.astype(np.float64)).mean())


def view_activity(
    frames: Iterable[Frame],
    *,
    lag: int,
    stream: str,
    episode: str | None = None,
    lags: Sequence[int] = (),
    thumbnails: bool = False,
) -> ViewActivity:
    """Reduce a stream of decoded frames to ``d_t`` at ``lag`` (and at every lag of ``lags``),
    keyframe flags and frame times (and with ``thumbnails`` a coarse pixel grid of each
    frame), holding ``max`` of the lags in images.

    Raises:
        DecodeError: The frame size changes inside the stream.
    """
    order = list(dict.fromkeys([lag, *lags]))
    depth = max(order)
    ring: deque[np.ndarray] = deque(maxlen=depth)
    diffs: dict[int, list[float]] = {k: [] for k in order}
    key: list[bool] = []
    times: list[int] = []
    timed = True
    thumbs: list[np.ndarray] = []
    step = 1
    shape: tuple[int, ...] | None = None
    nan = float("nan")
    for frame in frames:
        image = frame.image
        if shape is None:
            shape = image.shape
            step = max(1, min(shape[0], shape[1]) // THUMBNAIL_SIDE)
        elif image.shape != shape:
            raise DecodeError(
                f"frame {len(key)} is {image.shape[1]}x{image.shape[0]} but the stream started at "
                f"{shape[1]}x{shape[0]}; tactile views must keep one resolution",
                episode=episode,
                stream=stream,
            )
        held = len(ring)
        for k, out in diffs.items():
            # ring[-k] is the image k frames back
            out.append(frame_difference(image, ring[held - k]) if held >= k else nan)
        key.append(bool(frame.keyframe))
        if thumbnails:
            thumbs.append(image[::step, ::step].copy())
        if frame.time_ns is None:
            timed = False
        elif timed:
            times.append(frame.time_ns)
        ring.append(image)
    height, width = (shape[0], shape[1]) if shape is not None else (0, 0)
    return ViewActivity(
        stream=stream,
        diffs={k: np.asarray(v, dtype=np.float64) for k, v in diffs.items()},
        keyframe=np.asarray(key, dtype=bool),
        height=height,
        width=width,
        times_ns=np.asarray(times, dtype=np.int64) if timed and key else None,
        thumbnails=np.stack(thumbs) if thumbs else None,
    )


def combine_views(
    views: Sequence[ViewActivity],
    *,
    numeric_frames: int,
    lag: int,
    drop_keyframes: bool = True,
    episode: str | None = None,
) -> Activity:
    """Truncate views to the shortest and to the numeric length, average ``d_t`` at ``lag``
    (one of the lags the views were reduced at) over them, mark drops.

    Raises:
        SourceError: No tactile view was given.
    """
    if not views:
        raise SourceError("no tactile views to analyse; name them in the schema's views", episode=episode)
    n = min(numeric_frames, *(v.frames for v in views))
    c_t = np.mean(np.stack([v.diffs[lag][:n] for v in views]), axis=0) if n > 0 else np.zeros(0)
    key = np.zeros(n, dtype=bool)
    intra_only = tuple(v.stream for v in views if is_intra_only(v))
    for v in views:
        if v.stream not in intra_only:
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
        intra_only=intra_only,
    )


def is_intra_only(view: ViewActivity) -> bool:
    """Whether every frame of a view (more than one) is a keyframe: an uncompressed message
    stream (``sensor_msgs/Image``) or intra-only video, where keyframes are not artifacts."""
    return view.frames > 1 and bool(view.keyframe.all())
