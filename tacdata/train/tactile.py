"""Tactile values as upstream TacPAC's loader feeds them: stress maps, signed residuals or raw.

Upstream (``starVLA/dataloader/vla/tactile_stress.py``) turns every tactile view into a map
in [-1, 1] before the model sees it; the model's tactile branch only clamps to [-1, 1]. Per
tactile view and per episode (DESIGN.md, "Tactile values"):

* ``stress``: grey ``g = RGB . (0.299, 0.587, 0.114)``; from the episode's first
  ``baseline_frames`` frames ``baseline`` = per-pixel median and ``noise`` = per-pixel 99th
  percentile of ``|g - baseline|``; per frame ``cleaned = max(|g - baseline| - noise -
  margin, 0)``, Gaussian blur of ``blur_sigma`` (OpenCV's kernel-from-sigma rule: 8 sigma + 1
  taps for float images, reflect-101 borders), value ``2 * clip(cleaned * gain / 255, 0, 1) - 1``
  on all three channels.
* ``residual`` (upstream's "signed" mode): ``clip((frame - frame_0) / 255, -1, 1)`` per channel.
* ``raw``: 8-bit frames, not flagged tactile (upstream's raw mode sends them down the RGB branch).

The blur is upstream's ``cv2.GaussianBlur(cleaned, (0, 0), sigma)`` on float32: its kernel
(``cv2.getGaussianKernel``, ``round(8 sigma + 1) | 1`` taps) and reflect-101 borders, run as
two 1-D ``cv2.filter2D`` passes (:func:`gaussian_blur`). Those take about 25% less time than
``GaussianBlur``'s own separable engine on a 128x128 tile (its row pass is the slow half) and
equal it within float32 rounding (the row pass bit for bit, the sum over the column kernel in
another order: 1e-6 relative at most, 1e-7 of a map value). It runs one frame at a time and
only on frames with a pixel above the noise floor (a blur of zeros is zeros). Every other step
is an OpenCV call on one frame too, while it sits in cache (:func:`_stress_maps`); numpy's
whole-clip passes cost about as much again as the blur. A forked child must
not touch the OpenCV thread pool its parent started, not even to resize it (it hangs in
``pthread_cond_destroy``, opencv/opencv#5150): a fork hook sets the parent to one thread just
before each fork and restores its setting after, so every forked ``DataLoader`` worker runs
OpenCV inline on one thread. A test checks that forked workers, with the parent's pool in use,
give the single-process maps.
"""

from __future__ import annotations

import enum
import os
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from tacdata.errors import DatasetError

__all__ = [
    "BaselineCache",
    "TactileMode",
    "TactileTransform",
    "compute_baseline",
    "gaussian_blur",
    "to_gray",
]

GRAY_WEIGHTS = np.array([0.299, 0.587, 0.114], dtype=np.float32)


class TactileMode(enum.StrEnum):
    """What tactile views hold when they reach the model."""

    STRESS = "stress"  # upstream's training config (tactile_residual_mode: stress)
    RESIDUAL = "residual"  # upstream's code default ("signed")
    RAW = "raw"  # 8-bit frames through the RGB branch


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """``(..., H, W, 3)`` RGB to ``(..., H, W)`` float32 grey (BT.601 weights, float32 math)."""
    return rgb.astype(np.float32) @ GRAY_WEIGHTS


_PARENT_THREADS: list[int] = []


def _cv2_one_thread_before_fork() -> None:
    """Before a fork: bring OpenCV down to one thread in the parent, which owns its pool.

    A forked child inherits the pool's state but not its threads: a pool call there, or
    ``cv2.setNumThreads`` there, waits on threads that do not exist (``pthread_cond_destroy``
    hangs; opencv/opencv#5150). Stopped in the parent, the child's OpenCV runs inline, one
    thread per ``DataLoader`` worker (the workers already fill the cores).
    """
    _PARENT_THREADS.append(cv2.getNumThreads())
    cv2.setNumThreads(1)


def _cv2_restore_after_fork() -> None:
    """After a fork, in the parent: its own OpenCV thread setting again."""
    if _PARENT_THREADS:
        cv2.setNumThreads(_PARENT_THREADS.pop())


os.register_at_fork(before=_cv2_one_thread_before_fork, after_in_parent=_cv2_restore_after_fork)


def compute_baseline(gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grey frames ``(N, H, W)`` to ``(median baseline, 99th-percentile noise floor)``, float32."""
    stack = gray.astype(np.float32)
    baseline = np.median(stack, axis=0).astype(np.float32)
    noise = np.percentile(np.abs(stack - baseline), 99, axis=0).astype(np.float32)
    return baseline, noise


def gaussian_kernels(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The float32 kernel ``cv2.GaussianBlur(src32f, (0, 0), sigma)`` builds, as a ``(1, taps)``
    row and a ``(taps, 1)`` column (``round(8 sigma + 1) | 1`` taps, OpenCV's rule for floats)."""
    taps = round(sigma * 8 + 1) | 1  # cvRound: half to even, as round()
    kernel = cv2.getGaussianKernel(taps, sigma, cv2.CV_32F)
    return np.ascontiguousarray(kernel.reshape(1, taps)), np.ascontiguousarray(kernel.reshape(taps, 1))


def gaussian_blur(
    src: np.ndarray, sigma: float, dst: np.ndarray | None = None, scratch: np.ndarray | None = None
) -> np.ndarray:
    """``cv2.GaussianBlur(src, (0, 0), sigma)`` of a float32 ``(H, W)`` image, into ``dst``.

    The same kernel and borders (reflect-101) as two 1-D ``cv2.filter2D`` passes, rows into
    ``scratch`` then columns into ``dst`` (``src`` may be ``dst``). Equal to ``GaussianBlur``
    within float32 rounding; about 25% faster on 128x128 (see the module docstring).
    """
    dst = np.empty_like(src) if dst is None else dst
    _blur(src, gaussian_kernels(sigma), dst, np.empty_like(src) if scratch is None else scratch)
    return dst


def _blur(
    src: np.ndarray, kernels: tuple[np.ndarray, np.ndarray], dst: np.ndarray, scratch: np.ndarray
) -> None:
    """The two passes of :func:`gaussian_blur`, kernels given (made once per clip)."""
    row, column = kernels
    cv2.filter2D(src, -1, row, dst=scratch, borderType=cv2.BORDER_REFLECT_101)
    cv2.filter2D(scratch, -1, column, dst=dst, borderType=cv2.BORDER_REFLECT_101)


@dataclass(frozen=True)
class TactileTransform:
    """A tactile mode and its options; defaults are upstream's (``tactile_stress.py``).

    Attributes:
        mode: ``stress`` (default, upstream's training default), ``residual`` or ``raw``.
        gain: Stress gain (``tactile_stress_gain``, 10).
        margin: Grey levels subtracted above the noise floor (2).
        blur_sigma: Gaussian blur sigma in pixels of the view the transform sees (2; 0 = none).
        baseline_frames: Episode frames the stress baseline and noise floor come from
            (``tactile_stress_baseline_frames``, 15).
    """

    mode: TactileMode = TactileMode.STRESS
    gain: float = 10.0
    margin: float = 2.0
    blur_sigma: float = 2.0
    baseline_frames: int = 15

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "mode", TactileMode(self.mode))
        except ValueError:
            raise DatasetError(
                f"tactile mode {self.mode!r} must be one of {', '.join(m.value for m in TactileMode)}"
            ) from None
        if self.baseline_frames < 1 or self.gain <= 0 or self.blur_sigma < 0 or self.margin < 0:
            raise DatasetError(
                f"tactile options need baseline_frames >= 1, gain > 0, blur_sigma >= 0 and margin >= 0, "
                f"got {self}"
            )

    @property
    def flagged(self) -> bool:
        """Whether views are sent flagged ``image_is_tactile`` (every mode but raw)."""
        return self.mode is not TactileMode.RAW

    @property
    def reference_frames(self) -> int:
        """Episode frames the per-episode reference needs (15 for stress, 1 for residual, 0 for raw)."""
        return {TactileMode.STRESS: self.baseline_frames, TactileMode.RESIDUAL: 1}.get(self.mode, 0)

    def reference(self, first: np.ndarray) -> Any:
        """The per-episode reference from a view's first frames ``(N, H, W, 3)`` uint8."""
        if self.mode is TactileMode.STRESS:
            baseline, noise = compute_baseline(to_gray(first))
            noise += np.float32(self.margin)  # the per-pixel floor a frame must exceed
            return baseline, noise
        if self.mode is TactileMode.RESIDUAL:
            return first[0].astype(np.float32)
        return None

    @property
    def channels(self) -> int:
        """Channels :meth:`apply` returns: 1 for stress (one grey map, repeated to 3 only when
        the views are handed over), 3 for residual and raw."""
        return 1 if self.mode is TactileMode.STRESS else 3

    def apply(self, frames: np.ndarray, reference: Any, out: np.ndarray | None = None) -> np.ndarray:
        """Frames ``(N, H, W, 3)`` uint8 of one view to ``(N, H, W, C)`` float32 in [-1, 1].

        ``C`` is :attr:`channels`: stress maps are grey, one channel (upstream repeats it to
        three); ``raw`` returns the frames unchanged (uint8). ``out``, when given, is the
        ``(N, H, W, C)`` float32 array to write into (a view of a batch of views, so the maps
        are not copied again to stack them); it is returned.
        """
        if self.mode is TactileMode.RAW:
            return frames
        if out is None:
            out = np.empty((*frames.shape[:3], self.channels), dtype=np.float32)
        if self.mode is TactileMode.RESIDUAL:
            np.subtract(frames, reference, out=out, dtype=np.float32)
            out *= np.float32(1.0 / 255.0)
            np.clip(out, -1.0, 1.0, out=out)
            return out
        baseline, floor = reference
        _stress_maps(frames, baseline, floor, self, out[..., 0])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode.value,
            "gain": self.gain,
            "margin": self.margin,
            "blur_sigma": self.blur_sigma,
            "baseline_frames": self.baseline_frames,
        }


def _stress_maps(
    frames: np.ndarray, baseline: np.ndarray, floor: np.ndarray, opts: TactileTransform, out: np.ndarray
) -> None:
    """Stress maps of ``(N, H, W, 3)`` uint8 frames into ``out`` (``(N, H, W)`` float32 views).

    One frame at a time, every step an OpenCV call on that frame while it sits in cache
    (a 128x128 frame is 64 KiB): grey, ``|g - baseline|``, minus the floor (noise plus
    margin), zero below it, blur, then ``2 * clip(c * gain / 255, 0, 1) - 1`` as one scale
    and shift and an upper clip (``c >= 0``, so the lower bound holds by itself). Below the
    floor a map is exactly zero and the blur of zeros is zero, so such frames skip the blur.
    Equal to the numpy formulas within float32 rounding (grey: 2e-5 grey levels).
    """
    h, w = frames.shape[1:3]
    tile = np.empty((h, w, 3), dtype=np.uint8)
    rgb = np.empty((h, w, 3), dtype=np.float32)
    rows = np.empty((h, w), dtype=np.float32)  # the blur's row pass
    minus_one = np.full((h, w), -1.0, dtype=np.float32)
    scale = 2.0 * opts.gain / 255.0
    sigma = float(opts.blur_sigma)
    kernels = gaussian_kernels(sigma) if sigma > 0 else None
    direct = all(out[k].flags.c_contiguous for k in range(len(out)))
    scratch = None if direct else np.empty((h, w), dtype=np.float32)
    for k in range(len(frames)):
        m = out[k] if scratch is None else scratch  # OpenCV writes only into contiguous frames
        # a canvas tile is strided: numpy casts a contiguous copy of it about twice as fast
        np.copyto(tile, frames[k])
        np.copyto(rgb, tile)
        cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY, dst=m)
        cv2.absdiff(m, baseline, dst=m)
        cv2.subtract(m, floor, dst=m)
        cv2.threshold(m, 0.0, 0.0, cv2.THRESH_TOZERO, dst=m)
        if kernels is not None and cv2.hasNonZero(m):
            _blur(m, kernels, m, rows)
        cv2.scaleAdd(m, scale, minus_one, dst=m)
        cv2.threshold(m, 1.0, 0.0, cv2.THRESH_TRUNC, dst=m)
        if scratch is not None:
            out[k] = scratch


class BaselineCache:
    """Per-episode tactile references of one process, least recently used dropped first.

    Each entry is one episode's references, two ``h x w`` float32 maps per tactile view for
    stress (one frame for residual) whatever the episode's length; entries are kept up to
    ``max_bytes`` in all, so a worker's memory is bounded by the budget, not by episode length
    or count. The budget should hold the episodes a worker samples from: a miss decodes the
    episode's first frames again (about as long as a sample). Not pickled: every
    ``DataLoader`` worker builds its own.
    """

    def __init__(self, max_bytes: int = 256 * 2**20) -> None:
        self.max_bytes = int(max_bytes)
        self._entries: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()
        self.nbytes = 0
        self.misses = 0

    def __getstate__(self) -> dict[str, Any]:
        return {"max_bytes": self.max_bytes, "_entries": OrderedDict(), "nbytes": 0, "misses": 0}

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """The cached value of ``key``, computing it on a miss."""
        if key in self._entries:
            self._entries.move_to_end(key)
            return self._entries[key][0]
        self.misses += 1
        value = compute()
        size = _nbytes(value)
        self._entries[key] = (value, size)
        self.nbytes += size
        while self.nbytes > self.max_bytes and len(self._entries) > 1:
            self.nbytes -= self._entries.popitem(last=False)[1][1]
        return value

    def __len__(self) -> int:
        return len(self._entries)


def _nbytes(value: Any) -> int:
    """Bytes of the arrays in a (nested tuple of) reference(s)."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, tuple | list):
        return sum(_nbytes(v) for v in value)
    return 0
