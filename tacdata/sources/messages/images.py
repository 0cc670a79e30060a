"""Image messages to ``(H, W, 3)`` uint8 RGB arrays.

Raw images (``sensor_msgs/Image``, ``foxglove.RawImage``): ``rgb8``, ``bgr8``, ``rgba8``,
``bgra8``, ``mono8`` (and OpenCV's ``8UC1``/``8UC3``/``8UC4``, read as BGR); the camera formats
UVC devices and Jetsons publish, converted by OpenCV as ``cv_bridge`` does: YUV 4:2:2
(``yuv422``/``uyvy`` = UYVY, ``yuv422_yuy2``/``yuyv`` = YUYV), NV12/NV21 and 8-bit Bayer
(``bayer_rggb8``, ``bayer_bggr8``, ``bayer_gbrg8``, ``bayer_grbg8``); and 16-bit depth
(``mono16``, ``16UC1``) scaled to 8 bits by a fixed, declared ``depth_max`` (the raw value
shown white; never per frame, never silently).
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
    "8uc4": (4, 1),
    "mono8": (1, 1),
    "8uc1": (1, 1),
    "mono16": (1, 2),
    "16uc1": (1, 2),
    "yuv422": (2, 1),
    "uyvy": (2, 1),
    "yuv422_yuy2": (2, 1),
    "yuyv": (2, 1),
    "bayer_rggb8": (1, 1),
    "bayer_bggr8": (1, 1),
    "bayer_gbrg8": (1, 1),
    "bayer_grbg8": (1, 1),
    "nv12": (1, 1),
    "nv21": (1, 1),
}

#: Encodings OpenCV converts to RGB, by the name of its ``cvtColor`` code. OpenCV names a Bayer
#: pattern by its second row, so ROS's ``rggb`` is OpenCV's ``BG`` (as in ``cv_bridge``).
_OPENCV_CODES = {
    "yuv422": "COLOR_YUV2RGB_UYVY",
    "uyvy": "COLOR_YUV2RGB_UYVY",
    "yuv422_yuy2": "COLOR_YUV2RGB_YUY2",
    "yuyv": "COLOR_YUV2RGB_YUY2",
    "bayer_rggb8": "COLOR_BayerBG2RGB",
    "bayer_bggr8": "COLOR_BayerRG2RGB",
    "bayer_gbrg8": "COLOR_BayerGR2RGB",
    "bayer_grbg8": "COLOR_BayerGB2RGB",
    "nv12": "COLOR_YUV2RGB_NV12",
    "nv21": "COLOR_YUV2RGB_NV21",
}
#: Semi-planar formats: a full-size Y plane, then a half-height interleaved chroma plane.
_SEMI_PLANAR = ("nv12", "nv21")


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
    # the chroma plane of NV12/NV21 adds half the rows again, at the same step
    stored_rows = height * 3 // 2 if encoding in _SEMI_PLANAR else height
    if step < width * channels * depth or len(data) < stored_rows * step:
        raise DecodeError(
            f"raw image {width}x{height} {encoding} needs {stored_rows * step} bytes (step {step}), "
            f"message has {len(data)}"
        )
    rows = np.frombuffer(data, dtype=np.uint8, count=stored_rows * step).reshape(stored_rows, step)
    pixels = rows[:, : width * channels * depth]
    if encoding in _OPENCV_CODES:
        return _opencv_to_rgb(pixels, encoding, width, height)
    if depth == 2:
        big = bool(get(msg, "is_bigendian", False))
        values = np.ascontiguousarray(pixels).view(">u2" if big else "<u2").reshape(height, width)
        return _depth_to_rgb(values, depth_max, encoding)
    image = pixels.reshape(height, width, channels)
    if channels == 1:
        return np.repeat(image, 3, axis=2)
    if encoding in ("bgr8", "8uc3"):
        return np.ascontiguousarray(image[:, :, ::-1])
    if encoding in ("bgra8", "8uc4"):
        return np.ascontiguousarray(image[:, :, 2::-1])
    if encoding == "rgba8":
        return np.ascontiguousarray(image[:, :, :3])
    return image.copy()


def _opencv_to_rgb(pixels: np.ndarray, encoding: str, width: int, height: int) -> np.ndarray:
    """YUV 4:2:2, NV12/NV21 and Bayer rows (padding already cut) to RGB through OpenCV."""
    import cv2

    subsampled = encoding not in _SEMI_PLANAR and not encoding.startswith("bayer")
    if (subsampled and width % 2) or (encoding in _SEMI_PLANAR and (width % 2 or height % 2)):
        raise DecodeError(
            f"raw image {width}x{height} {encoding}: chroma is shared by pixel pairs, so the "
            f"{'width and height' if encoding in _SEMI_PLANAR else 'width'} must be even"
        )
    image = np.ascontiguousarray(pixels)
    if subsampled:
        image = image.reshape(height, width, 2)
    rgb: np.ndarray = cv2.cvtColor(image, getattr(cv2, _OPENCV_CODES[encoding]))
    return rgb


def _depth_to_rgb(values: np.ndarray, depth_max: int | None, what: str) -> np.ndarray:
    """16-bit values to grey RGB by the declared fixed scale (never per frame)."""
    if depth_max is None:
        raise DecodeError(
            f"16-bit image ({what}) needs a fixed scale to 8 bits: set `depth_max` on its "
            "stream in the rig schema (the raw value shown white, e.g. 4000 for 4 m of depth in mm)"
        )
    gray = (np.minimum(values, depth_max).astype(np.uint32) * 255 // depth_max).astype(np.uint8)
    return np.repeat(gray[:, :, None], 3, axis=2)


def compressed_to_rgb(msg: Any, *, depth_max: int | None = None) -> np.ndarray:
    """Decode a JPEG or PNG image message to RGB.

    A 16-bit PNG (depth published through ``image_transport``'s png plugin) is scaled by
    ``depth_max`` exactly as a raw ``mono16`` image is; grey and RGBA images become RGB.

    Raises:
        DecodeError: The payload is not a decodable JPEG/PNG, is ``compressedDepth`` data, or
            is 16-bit without ``depth_max``.
    """
    import cv2

    fmt = str(get(msg, "format", "")).lower()
    data = np.frombuffer(as_bytes(get(msg, "data", b"")), dtype=np.uint8)
    if "compresseddepth" in fmt:
        raise DecodeError(f"compressed depth images ({fmt!r}) are not supported; record them as mono16")
    if data.size == 0:
        raise DecodeError(f"compressed image ({fmt or 'no format'}) has no data")
    # PNG as stored (16-bit depth, grey, alpha); JPEG as before, with its EXIF orientation applied
    png = data[:8].tobytes() == b"\x89PNG\r\n\x1a\n"
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED if png else cv2.IMREAD_COLOR)
    if image is None:
        raise DecodeError(
            f"compressed image ({fmt or 'no format'}, {data.size} bytes) is not a decodable JPEG or PNG"
        )
    if image.dtype == np.uint16:
        if image.ndim == 3:  # 16-bit colour: its own scale, the top byte
            image = np.right_shift(image, 8).astype(np.uint8)
        else:
            return _depth_to_rgb(image, depth_max, f"{fmt or 'png'}, 16-bit")
    if image.dtype != np.uint8:
        raise DecodeError(
            f"compressed image ({fmt or 'no format'}) has {image.dtype} pixels; expected 8 or 16 bits"
        )
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    code = cv2.COLOR_BGRA2RGB if image.shape[2] == 4 else cv2.COLOR_BGR2RGB
    rgb: np.ndarray = cv2.cvtColor(image, code)
    return rgb
