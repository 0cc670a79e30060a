"""Scaling while decoding: the same tiles as resizing afterwards, on real encoded video."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from tacdata.canvas import Fit, Tile, TileKind, fit_image, scaled_size
from tacdata.video.decode import iter_decoded, set_threads
from tacdata.video.encode import VideoEncoder, VideoSettings
from tacdata.video.scale import frame_to_array, resize_image, target_size


def _texture(h: int, w: int, k: int) -> np.ndarray:
    """A smooth moving pattern with fine detail (what area averaging must not alias)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    r = 127 + 100 * np.sin(x / 7.0 + k / 5) * np.cos(y / 11.0)
    g = 127 + 100 * np.sin((x + y) / 13.0 - k / 7)
    b = 127 + 60 * np.sin(x / 3.0) * np.sin(y / 3.0)
    return np.clip(np.stack([r, g, b], axis=-1), 0, 255).astype(np.uint8)


def _as_420(image: np.ndarray) -> np.ndarray:
    """The image after a round trip through yuv420p, as the canvas encoder stores it."""
    frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
    return frame.reformat(format="yuv420p").reformat(format="rgb24").to_ndarray().astype(float)


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("scale") / "clip.mp4"
    settings = VideoSettings(codec="libx264", crf=12, gop=10)
    with VideoEncoder(path, width=320, height=240, fps=30, settings=settings) as enc:
        for k in range(12):
            enc.write(_texture(240, 320, k))
    return path


@pytest.mark.parametrize(
    ("w", "h", "fit"),
    [(128, 128, Fit.CROP), (64, 64, Fit.STRETCH), (200, 100, Fit.CROP), (480, 360, Fit.STRETCH)],
)
def test_decoder_scaled_tile_matches_resize_after_decoding(clip: Path, w: int, h: int, fit: Fit) -> None:
    tile = Tile("view", TileKind.VISUAL, 0, 0, w, h, fit, "view")
    full = [f.image for f in iter_decoded(clip)]
    scaled = [f.image for f in iter_decoded(clip, size=tile.scaled_size)]
    assert len(full) == len(scaled) == 12
    for a, b in zip(full, scaled, strict=True):
        assert b.shape[:2] == tile.scaled_size(320, 240)[::-1]
        want = fit_image(a, w, h, fit)
        got = fit_image(b, w, h, fit)  # only crops: the decoder already scaled it
        assert got.shape == (h, w, 3)
        # FFmpeg scales chroma at 4:2:0 resolution; stored as the 4:2:0 canvas is, they agree
        assert np.abs(_as_420(got) - _as_420(want)).mean() < 2.5


def test_scaled_size_is_a_fixed_point() -> None:
    for src in [(640, 480), (480, 640), (341, 256), (100, 100), (1280, 720)]:
        for fit in Fit:
            size = scaled_size(*src, 256, 256, fit)
            assert scaled_size(*size, 256, 256, fit) == size
            assert size[0] >= 256 and size[1] >= 256
    assert scaled_size(640, 480, 256, 256, Fit.CROP) == (341, 256)
    assert scaled_size(640, 480, 128, 128, Fit.STRETCH) == (128, 128)


def test_frame_to_array_keeps_size_when_not_asked(clip: Path) -> None:
    with av.open(str(clip)) as c:
        frame = next(c.decode(video=0))
        assert frame_to_array(frame).shape == (240, 320, 3)
        assert frame_to_array(frame, size=(320, 240)).shape == (240, 320, 3)
        assert frame_to_array(frame, size=lambda w, h: (w // 2, h // 2)).shape == (120, 160, 3)
        assert frame_to_array(frame, size=(640, 480)).shape == (480, 640, 3)  # enlarging works too


def test_resize_image_and_target_size() -> None:
    image = _texture(90, 120, 0)
    assert resize_image(image, (120, 90)) is image
    assert resize_image(image, (60, 45)).shape == (45, 60, 3)
    assert resize_image(image, lambda w, h: (w * 2, h * 2)).shape == (180, 240, 3)
    assert target_size((7, 9), 1, 1) == (7, 9)


def test_single_thread_decoding_is_one_thread(clip: Path) -> None:
    with av.open(str(clip)) as c:
        vs = c.streams.video[0]
        set_threads(vs.codec_context, False)
        assert vs.codec_context.thread_count == 1
        assert sum(1 for _ in c.decode(vs)) == 12
    with av.open(str(clip)) as c:
        vs = c.streams.video[0]
        set_threads(vs.codec_context, True)
        assert vs.codec_context.thread_type.name in ("FRAME|SLICE", "AUTO") or vs.codec_context.thread_type
    one = [f.image for f in iter_decoded(clip, threads=False)]
    many = [f.image for f in iter_decoded(clip, threads=True)]
    assert all(np.array_equal(a, b) for a, b in zip(one, many, strict=True))
