"""Scale frames to a target size: decoded PyAV frames in FFmpeg's scaler, arrays in OpenCV.

Both shrink by area averaging (no aliasing of fine tactile texture) and enlarge bilinearly.
Scaling a decoded frame while it is converted to RGB (one ``swscale`` pass) costs less than
converting at full size and resizing afterwards, which matters when four 480x640 views are
tiled onto the canvas at every control tick.
"""

from __future__ import annotations

from collections.abc import Callable

import av
import cv2
import numpy as np

__all__ = ["ScaleTo", "Size", "frame_to_array", "resize_image", "target_size"]

#: ``(width, height)`` in pixels, the order OpenCV and FFmpeg take sizes in.
Size = tuple[int, int]
#: A target size, or a function of a frame's stored ``(width, height)`` giving it (e.g.
#: :meth:`tacdata.canvas.Tile.scaled_size`, so nobody has to probe a stream's size first).
ScaleTo = Size | Callable[[int, int], Size]


def target_size(scale_to: ScaleTo, width: int, height: int) -> Size:
    """The size a ``width`` x ``height`` frame is scaled to."""
    return scale_to(width, height) if callable(scale_to) else scale_to


def _shrinks(src_w: int, src_h: int, size: Size) -> bool:
    return size[0] * size[1] < src_w * src_h


def frame_to_array(frame: av.VideoFrame, *, fmt: str = "rgb24", size: ScaleTo | None = None) -> np.ndarray:
    """Convert a decoded frame to an ``(H, W, 3)`` array, scaled to ``size`` when given."""
    if size is None:
        return frame.to_ndarray(format=fmt)
    size = target_size(size, frame.width, frame.height)
    if (frame.width, frame.height) == tuple(size):
        return frame.to_ndarray(format=fmt)
    interpolation = "AREA" if _shrinks(frame.width, frame.height, size) else "BILINEAR"
    return frame.reformat(
        width=int(size[0]), height=int(size[1]), format=fmt, interpolation=interpolation
    ).to_ndarray()


def resize_image(image: np.ndarray, size: ScaleTo) -> np.ndarray:
    """Resize an ``(H, W, C)`` uint8 array to ``size`` (returned as is when already that size)."""
    w, h = (int(v) for v in target_size(size, image.shape[1], image.shape[0]))
    if image.shape[1] == w and image.shape[0] == h:
        return image
    interpolation = cv2.INTER_AREA if _shrinks(image.shape[1], image.shape[0], (w, h)) else cv2.INTER_LINEAR
    return cv2.resize(image, (w, h), interpolation=interpolation)
