"""Message types, options, field access and the image and table converters."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tacdata.errors import DecodeError, SchemaError
from tacdata.sources.base import StreamKind
from tacdata.sources.messages import MessageKind, SourceOptions, TimeSource, message_kind, normalize_type
from tacdata.sources.messages.fields import stamp_ns
from tacdata.sources.messages.images import compressed_to_rgb, raw_to_rgb
from tacdata.sources.messages.tables import TableBuilder, select_field
from tacdata.sources.messages.types import stream_kind


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("sensor_msgs/msg/Image", MessageKind.IMAGE),
        ("sensor_msgs/Image", MessageKind.IMAGE),
        ("foxglove.CompressedVideo", MessageKind.COMPRESSED_VIDEO),
        ("foxglove_msgs/msg/CompressedVideo", MessageKind.COMPRESSED_VIDEO),
        ("foxglove.RawImage", MessageKind.IMAGE),
        ("sensor_msgs/msg/JointState", MessageKind.JOINT_STATE),
        ("std_msgs/msg/Float64MultiArray", MessageKind.ARRAY),
        ("std_msgs/Bool", MessageKind.SCALAR),
        ("std_msgs/msg/String", MessageKind.TEXT),
        ("rcl_interfaces/msg/Log", None),
    ],
)
def test_message_kind(name: str, kind: MessageKind | None) -> None:
    assert message_kind(name) is kind


def test_normalize_and_stream_kind() -> None:
    assert normalize_type("sensor_msgs.msg.Image") == "sensor_msgs/Image"
    assert stream_kind("/cameras/left_wrist_left_tactile", MessageKind.COMPRESSED_VIDEO) is StreamKind.TACTILE
    assert stream_kind("/cameras/third_view", MessageKind.IMAGE) is StreamKind.CAMERA
    assert stream_kind("/joint_states", MessageKind.JOINT_STATE) is StreamKind.TABLE
    assert stream_kind("/episode", MessageKind.TEXT) is None


def test_options_from_mapping() -> None:
    opts = SourceOptions.from_mapping(
        {"time_source": "LOG", "time_sources": {"/a": "header"}, "episode_marker": "/episode"}
    )
    assert opts.time_source_of("/a") is TimeSource.HEADER
    assert opts.time_source_of("/b") is TimeSource.LOG
    assert opts.episode_marker == "/episode"
    with pytest.raises(SchemaError, match=r"unknown source option\(s\) marker; known: .*episode_marker"):
        SourceOptions.from_mapping({"marker": "/episode"})
    with pytest.raises(SchemaError, match=r"time_source: expected one of header, log, publish, found 'wall'"):
        SourceOptions.from_mapping({"time_source": "wall"})


def test_stamps_from_every_decoder_shape() -> None:
    assert stamp_ns({"header": {"stamp": {"sec": 2, "nanosec": 5}}}) == 2_000_000_005
    assert stamp_ns({"timestamp": {"sec": 1, "nsec": 7}}) == 1_000_000_007
    assert stamp_ns({"header": {"stamp": {"sec": 0, "nanosec": 0}}}) is None  # unset stamp
    assert stamp_ns({"data": 1.0}) is None


def _raw(encoding: str, image: np.ndarray, *, pad: int = 0, big: bool = False) -> dict:
    h, w = image.shape[:2]
    rows = image.reshape(h, -1)
    if big:
        rows = image.astype(">u2").view(np.uint8).reshape(h, -1)
    elif image.dtype == np.uint16:
        rows = image.astype("<u2").view(np.uint8).reshape(h, -1)
    rows = np.concatenate([rows, np.zeros((h, pad), np.uint8)], axis=1)
    return {
        "encoding": encoding,
        "height": h,
        "width": w,
        "step": rows.shape[1],
        "is_bigendian": big,
        "data": rows.tobytes(),
    }


def test_raw_images() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (6, 5, 3), dtype=np.uint8)
    assert np.array_equal(raw_to_rgb(_raw("rgb8", rgb, pad=3)), rgb)
    assert np.array_equal(raw_to_rgb(_raw("bgr8", rgb[:, :, ::-1].copy())), rgb)
    gray = rgb[:, :, 0].copy()
    assert np.array_equal(raw_to_rgb(_raw("mono8", gray)), np.repeat(gray[:, :, None], 3, axis=2))
    depth = rng.integers(0, 65536, (6, 5), dtype=np.uint16)
    for big in (False, True):
        out = raw_to_rgb(_raw("mono16", depth, big=big), depth_max=4000)
        want = (np.minimum(depth, 4000).astype(np.int64) * 255 // 4000).astype(np.uint8)
        assert np.array_equal(out[:, :, 0], want) and out[:, :, 0].max() == 255
    with pytest.raises(DecodeError, match=r"16-bit image \(16uc1\) needs a fixed scale .* set `depth_max`"):
        raw_to_rgb(_raw("16UC1", depth))
    with pytest.raises(DecodeError, match=r"raw image encoding 'rgb16' is not supported"):
        raw_to_rgb(_raw("rgb16", rgb))
    short = _raw("rgb8", rgb)
    short["data"] = short["data"][:-1]
    with pytest.raises(DecodeError, match=r"raw image 5x6 rgb8 needs 90 bytes \(step 15\), message has 89"):
        raw_to_rgb(short)


def _blocks_image(h: int = 16, w: int = 24) -> np.ndarray:
    """RGB in 8x8 blocks of one colour: away from block edges, chroma subsampling (and
    FFmpeg's chroma filter) keeps it, so a conversion is exact up to YUV rounding."""
    rng = np.random.default_rng(1)
    blocks = rng.integers(40, 216, (h // 8, w // 8, 3), dtype=np.uint8)
    return np.repeat(np.repeat(blocks, 8, axis=0), 8, axis=1)


@pytest.mark.parametrize(
    ("encoding", "ffmpeg_format"),
    [
        ("yuv422", "uyvy422"),
        ("uyvy", "uyvy422"),
        ("yuv422_yuy2", "yuyv422"),
        ("yuyv", "yuyv422"),
        ("nv12", "nv12"),
        ("nv21", "nv21"),
    ],
)
def test_yuv_camera_formats_match_ffmpegs_conversion(encoding: str, ffmpeg_format: str) -> None:
    """What UVC cameras (DIGIT, GelSight Mini via usb_cam) and Jetsons publish, packed by FFmpeg."""
    import av

    rgb = _blocks_image()
    h, w = rgb.shape[:2]
    frame = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format=ffmpeg_format)
    step = w * 2 if ffmpeg_format.endswith("422") else w
    heights = [h] if ffmpeg_format.endswith("422") else [h, h // 2]
    data = b"".join(  # FFmpeg's planes without their row padding
        np.frombuffer(bytes(p), np.uint8).reshape(rows, p.line_size)[:, :step].tobytes()
        for p, rows in zip(frame.planes, heights, strict=True)
    )
    out = raw_to_rgb({"encoding": encoding, "height": h, "width": w, "step": step, "data": data})
    assert out.shape == (h, w, 3) and out.dtype == np.uint8
    inner = np.zeros((h, w), bool)
    for y in range(0, h, 8):
        for x in range(0, w, 8):
            inner[y + 2 : y + 6, x + 2 : x + 6] = True
    assert np.abs(out.astype(int) - rgb)[inner].max() <= 3  # limited-range YUV rounding both ways


@pytest.mark.parametrize(
    ("encoding", "pattern"),
    [("bayer_rggb8", "RGGB"), ("bayer_bggr8", "BGGR"), ("bayer_gbrg8", "GBRG"), ("bayer_grbg8", "GRBG")],
)
def test_bayer_patterns_demosaic_to_their_own_colours(encoding: str, pattern: str) -> None:
    """A one-colour scene mosaicked by the pattern comes back as that colour (R and B not swapped)."""
    colour = {"R": 200, "G": 100, "B": 50}
    h, w = 8, 10
    mosaic = np.empty((h, w), np.uint8)
    for dy in (0, 1):
        for dx in (0, 1):
            mosaic[dy::2, dx::2] = colour[pattern[2 * dy + dx]]
    out = raw_to_rgb({"encoding": encoding, "height": h, "width": w, "step": w, "data": mosaic.tobytes()})
    assert out.shape == (h, w, 3)
    assert np.array_equal(out[2:-2, 2:-2].reshape(-1, 3), np.tile([200, 100, 50], ((h - 4) * (w - 4), 1)))


def test_camera_format_errors_name_the_fix() -> None:
    odd = {"encoding": "yuyv", "height": 4, "width": 5, "step": 10, "data": bytes(40)}
    with pytest.raises(DecodeError, match=r"5x4 yuyv: chroma is shared by pixel pairs, so the width"):
        raw_to_rgb(odd)
    short = {"encoding": "nv12", "height": 4, "width": 4, "step": 4, "data": bytes(16)}
    with pytest.raises(DecodeError, match=r"raw image 4x4 nv12 needs 24 bytes \(step 4\), message has 16"):
        raw_to_rgb(short)
    bgra = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    assert np.array_equal(raw_to_rgb(_raw("8UC4", bgra)), bgra[:, :, 2::-1])


def test_compressed_grey_rgba_and_16_bit_png() -> None:
    rng = np.random.default_rng(2)
    grey = rng.integers(0, 256, (5, 7), dtype=np.uint8)
    png = cv2.imencode(".png", grey)[1].tobytes()
    want_grey = np.repeat(grey[:, :, None], 3, 2)
    assert np.array_equal(compressed_to_rgb({"format": "png", "data": png}), want_grey)
    rgba = rng.integers(0, 256, (5, 7, 4), dtype=np.uint8)
    png = cv2.imencode(".png", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA))[1].tobytes()
    assert np.array_equal(compressed_to_rgb({"format": "png", "data": png}), rgba[:, :, :3])
    depth = rng.integers(0, 65536, (5, 7), dtype=np.uint16)
    msg = {"format": "16UC1; png compressed", "data": cv2.imencode(".png", depth)[1].tobytes()}
    want = (np.minimum(depth, 4000).astype(np.int64) * 255 // 4000).astype(np.uint8)
    assert np.array_equal(compressed_to_rgb(msg, depth_max=4000)[:, :, 0], want)  # as raw mono16
    with pytest.raises(DecodeError, match=r"16-bit image \(16uc1; png compressed, 16-bit\) needs a fixed"):
        compressed_to_rgb(msg)


def test_compressed_images() -> None:
    rgb = np.zeros((8, 8, 3), np.uint8)
    rgb[:, :, 0] = 200
    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert ok
    assert np.array_equal(compressed_to_rgb({"format": "png", "data": png.tobytes()}), rgb)
    with pytest.raises(
        DecodeError, match=r"compressed image \(jpeg, 4 bytes\) is not a decodable JPEG or PNG"
    ):
        compressed_to_rgb({"format": "jpeg", "data": b"abcd"})


def test_joint_state_rows_by_name() -> None:
    builder = TableBuilder(MessageKind.JOINT_STATE)
    builder.add({"name": ["a", "b"], "position": [1.0, 2.0], "velocity": [], "effort": []}, 20)
    builder.add({"name": ["b", "a"], "position": [4.0, 3.0], "velocity": [], "effort": []}, 10)
    table, backwards = builder.build("/js", None)  # type: ignore[arg-type]
    assert backwards == 1
    assert list(table.columns) == ["position/a", "position/b"]
    assert table.time_ns.tolist() == [10, 20]
    assert table.columns["position/a"].tolist() == [3.0, 1.0]
    assert list(select_field(table, "position").columns) == ["a", "b"]
    with pytest.raises(DecodeError, match=r"joint names change at row 3: \['a', 'c'\] vs \['a', 'b'\]"):
        builder.add({"name": ["a", "c"], "position": [1.0, 2.0]}, 30)


def test_array_rows() -> None:
    builder = TableBuilder(MessageKind.ARRAY)
    builder.add({"data": [1.0, 2.0]}, 1)
    table, _ = builder.build("/arr", None)  # type: ignore[arg-type]
    assert list(table.columns) == ["data[0]", "data[1]"]
    with pytest.raises(DecodeError, match=r"array length changes from 2 to 3 at row 2"):
        builder.add({"data": [1.0, 2.0, 3.0]}, 2)
