"""Video logging: packets where rerun plays them, MP4 asset or images otherwise, episode segments."""

from __future__ import annotations

import io
from pathlib import Path

import av
import numpy as np
import pytest
import rerun as rr

from tacdata.errors import DecodeError
from tacdata.video import VideoEncoder, VideoSegment, VideoSettings, iter_decoded
from tacdata.view import SampleTimes, VideoMethod, log_video
from tacdata.view.video import scan_video

from .conftest import blobs, read_column, read_static

FPS = 30


def _frames(n: int, h: int = 64, w: int = 64) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    return [np.roll(base, 3 * i, axis=1) for i in range(n)]


def _encode(path: Path, settings: VideoSettings, n: int = 60) -> Path:
    with VideoEncoder(path, width=64, height=64, fps=FPS, settings=settings) as enc:
        for image in _frames(n):
            enc.write(image)
    return path


@pytest.fixture(scope="module")
def videos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("videos")
    return {
        "h264": _encode(root / "h264.mp4", VideoSettings(codec="libx264", gop=10, crf=20, scenecut=False)),
        "bframes": _encode(root / "bframes.mp4", VideoSettings(codec="libx264", gop=10, bframes=2, crf=20)),
        "av1": _encode(root / "av1.mp4", VideoSettings(codec="libsvtav1", gop=2, crf=30), n=30),
        "mpeg4": _encode(root / "mpeg4.avi", VideoSettings(codec="mpeg4", gop=10, crf=None), n=12),
    }


def _segment(path: Path, first: int, frames: int) -> VideoSegment:
    """The span of ``frames`` frames from frame ``first``, as ``meta/episodes`` would give it."""
    return VideoSegment(key="v", path=path, start_s=first / FPS, stop_s=(first + frames) / FPS, fps=FPS)


def _log(tmp_path: Path, path: Path, n: int, **kwargs) -> tuple[Path, object]:
    rrd = tmp_path / "video.rrd"
    rec = rr.RecordingStream("tacdata-test", recording_id=path.stem)
    rec.save(rrd)
    result = log_video(rec, "v", path, SampleTimes.regular(n, FPS), **kwargs)
    rec.flush()
    rec.disconnect()
    return rrd, result


def _decode_samples(rrd: Path, codec: str) -> list[np.ndarray]:
    _, samples = read_column(rrd, "v", "VideoStream:sample")
    ctx = av.CodecContext.create(codec, "r")
    out = []
    for sample in [*blobs(samples), None]:
        packet = av.Packet(sample) if sample is not None else None
        out += [f.to_ndarray(format="rgb24") for f in ctx.decode(packet)]
    return out


@pytest.mark.parametrize(
    ("name", "method"),
    [
        ("h264", VideoMethod.STREAM),
        ("bframes", VideoMethod.ASSET),
        ("av1", VideoMethod.ASSET),
        ("mpeg4", VideoMethod.IMAGE),
    ],
)
def test_method_follows_what_rerun_can_play(videos: dict[str, Path], name: str, method: VideoMethod) -> None:
    assert (
        log_video(rr.RecordingStream("tacdata-test"), "v", videos[name], SampleTimes.regular(60, FPS)).method
        is method
    )


def test_bframes_are_detected_from_packet_order(videos: dict[str, Path]) -> None:
    assert scan_video(videos["bframes"]).reordered
    assert not scan_video(videos["h264"]).reordered


def test_asset_video_references_every_frame(tmp_path: Path, videos: dict[str, Path]) -> None:
    rrd, result = _log(tmp_path, videos["av1"], 30)
    assert result.samples == 30
    index, refs = read_column(rrd, "v", "VideoFrameReference:timestamp")
    np.testing.assert_array_equal(index, np.arange(30))
    blob = read_static(rrd, "v", "AssetVideo:blob")
    assert blobs(blob)[0] == videos["av1"].read_bytes()
    own = rr.AssetVideo(path=videos["av1"]).read_frame_timestamps_nanos()
    np.testing.assert_array_equal(np.concatenate(refs.to_pylist()), own)


def test_image_fallback_logs_every_frame(tmp_path: Path, videos: dict[str, Path]) -> None:
    rrd, result = _log(tmp_path, videos["mpeg4"], 12)
    assert (result.method, result.samples) == (VideoMethod.IMAGE, 12)
    index, images = read_column(rrd, "v", "EncodedImage:blob")
    assert len(images) == 12
    np.testing.assert_array_equal(index, np.arange(12))


def test_segment_on_a_keyframe_streams_exactly_its_frames(tmp_path: Path, videos: dict[str, Path]) -> None:
    rrd, result = _log(tmp_path, videos["h264"], 20, segment=_segment(videos["h264"], 20, 20))
    assert (result.method, result.samples) == (VideoMethod.STREAM, 20)
    source = [f.image for f in iter_decoded(videos["h264"])][20:40]
    decoded = _decode_samples(rrd, "h264")
    assert len(decoded) == 20
    for mine, theirs in zip(decoded, source, strict=True):
        np.testing.assert_array_equal(mine, theirs)


def test_segment_off_a_keyframe_becomes_a_remuxed_asset(tmp_path: Path, videos: dict[str, Path]) -> None:
    rrd, result = _log(tmp_path, videos["h264"], 20, segment=_segment(videos["h264"], 15, 20))
    assert (result.method, result.samples) == (VideoMethod.ASSET, 20)
    _, refs = read_column(rrd, "v", "VideoFrameReference:timestamp")
    refs_ns = np.concatenate(refs.to_pylist())
    blob = blobs(read_static(rrd, "v", "AssetVideo:blob"))[0]
    with av.open(io.BytesIO(blob)) as container:
        vs = container.streams.video[0]
        frames = {
            round(float(f.pts * vs.time_base) * 1e9): f.to_ndarray(format="rgb24")
            for f in container.decode(vs)
        }
    source = [f.image for f in iter_decoded(videos["h264"])]
    for k, ref in enumerate(refs_ns):
        key = min(frames, key=lambda t: abs(t - ref))
        assert abs(key - ref) < 1e6
        np.testing.assert_array_equal(frames[key], source[15 + k])


def test_segment_past_the_end_names_the_mismatch(videos: dict[str, Path]) -> None:
    with pytest.raises(
        DecodeError,
        match=r"episode ep7, stream v, .*"
        r"holds 10 frames in \[1\.667, 2\.333\) s but the episode has 20",
    ):
        scan_video(videos["h264"], segment=_segment(videos["h264"], 50, 20), episode="ep7")


def test_missing_video_is_a_decode_error(tmp_path: Path) -> None:
    with pytest.raises(DecodeError, match="cannot demux video"):
        scan_video(tmp_path / "nope.mp4")
