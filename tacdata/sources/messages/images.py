"""Image messages to ``(H, W, 3)`` uint8 RGB arrays.

Raw images (``sensor_msgs/Image``, ``foxglove.RawImage``): ``rgb8``, ``bgr8``, ``rgba8``,
``bgra8``, ``mono8``, and 16-bit depth (``mono16``, ``16UC1``) scaled to 8 bits by a fixed,
declared ``depth_max`` (the raw value shown white; never per frame, never silently).
Compressed images (``sensor_msgs/CompressedImage``, ``foxglove.CompressedImage``): JPEG and
PNG through OpenCV.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tacdata.errors import DecodeError
from tacdata.sources.messages.fields import as_bytes, get

__all__ = ["RAW_ENCODINGS", "compressed_to_rgb", "raw_to_rgb"]

#: Raw encodings tacdata converts, with their channel count and bytes per channel.
RAW_ENCODINGS: dict[str, tuple[int, int]] = {
    "rgb8": (3, 1),
    "bgr8": (3, 1),
    "8uc3": (3, 1),
    "rgba8": (4, 1),
    "bgra8": (4, 1),
    "mono8": (1, 1),
    "8uc1": (1, 1),
    "mono16": (1, 2),
    "16uc1": (1, 2),
}


def raw_to_rgb(msg: Any, *, depth_max: int | None = None) -> np.ndarray:
    """Convert a raw image message to RGB, honouring ``step`` (row padding) and endianness.

    Args:
        msg: The image message.
        depth_max: 16-bit images only: the raw value mapped to 255
            (``gray = min(value, depth_max) * 255 // depth_max``).

    Raises:
        DecodeError: Unsupported encoding, fewer bytes than ``height * step``, or a 16-bit
            image without ``depth_max``.
    """
    encoding = str(get(msg, "encoding", "")).lower()
    if encoding not in RAW_ENCODINGS:
        raise DecodeError(
            f"raw image encoding {encoding!r} is not supported (supported: {', '.join(RAW_ENCODINGS)})"
        )
    channels, depth = RAW_ENCODINGS[encoding]
    height, width = int(get(msg, "height", 0)), int(get(msg, "width", 0))
    step = int(get(msg, "step", 0)) or width * channels * depth
    data = as_bytes(get(msg, "data", b""))
    if height <= 0 or width <= 0:
        raise DecodeError(f"raw image has an empty size {width}x{height}")
    if step < width * channels * depth or len(data) < height * step:
        raise DecodeError(
            f"raw image {width}x{height} {encoding} needs {height * step} bytes (step {step}), "
            f"message has {len(data)}"
        )
    rows = np.frombuffer(data, dtype=np.uint8, count=height * step).reshape(height, step)
    pixels = rows[:, : width * channels * depth]
    if depth == 2:
        if depth_max is None:
            raise DecodeError(
                f"16-bit image ({encoding}) needs a fixed scale to 8 bits: set `depth_max` on its "
                "stream in the rig schema (the raw value shown white, e.g. 4000 for 4 m of depth in mm)"
            )
        big = bool(get(msg, "is_bigendian", False))
        values = np.ascontiguousarray(pixels).view(">u2" if big else "<u2").reshape(height, width)
        gray = (np.minimum(values, depth_max).astype(np.uint32) * 255 // depth_max).astype(np.uint8)
        return np.repeat(gray[:, :, None], 3, axis=2)
    image = pixels.reshape(height, width, channels)
    if channels == 1:
        return np.repeat(image, 3, axis=2)
    if encoding in ("bgr8", "8uc3"):
        return np.ascontiguousarray(image[:, :, ::-1])
    if encoding == "bgra8":
        return np.ascontiguousarray(image[:, :, 2::-1])
    if encoding == "rgba8":
        return np.ascontiguousarray(image[:, :, :3])
    return image.copy()


def compressed_to_rgb(msg: Any) -> np.ndarray:
    """Decode a JPEG or PNG image message to RGB.

    Raises:
        DecodeError: The payload is not a decodable JPEG/PNG (or is 16-bit depth data).
    """
    import cv2

    fmt = str(get(msg, "format", "")).lower()
    data = np.frombuffer(as_bytes(get(msg, "data", b"")), dtype=np.uint8)
    if "compresseddepth" in fmt:
        raise DecodeError(f"compressed depth images ({fmt!r}) are not supported; record them as mono16")
    if data.size == 0:
        raise DecodeError(f"compressed image ({fmt or 'no format'}) has no data")
    image = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if image is None:
        raise DecodeError(
            f"compressed image ({fmt or 'no format'}, {data.size} bytes) is not a decodable JPEG or PNG"
        )
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
