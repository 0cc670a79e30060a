"""The one video index: packets' pts and keyframe flags agree with the decoder, segments read few GOPs."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from tacdata.errors import DecodeError
from tacdata.video import IndexCache, VideoEncoder, VideoIndex, VideoSegment, VideoSettings, iter_decoded

FPS = 30


def _encode(path: Path, settings: VideoSettings, n: int) -> Path:
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
    with VideoEncoder(path, width=64, height=64, fps=FPS, settings=settings) as enc:
        for i in range(n):
            # a scene cut at frame 37: the encoder adds a keyframe off the nominal GOP
            enc.write(np.roll(base if i < 37 else 255 - base, 3 * i, axis=1))
    return path


@pytest.fixture(scope="module")
def videos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("index")
    return {
        "h264": _encode(root / "h264.mp4", VideoSettings(codec="libx264", gop=10, crf=20), 120),
        "bframes": _encode(root / "b.mp4", VideoSettings(codec="libx264", gop=10, bframes=2, crf=20), 60),
    }


@pytest.mark.parametrize("name", ["h264", "bframes"])
def test_index_agrees_with_the_decoded_frames(videos: dict[str, Path], name: str) -> None:
    index = VideoIndex.read(videos[name])
    frames = list(iter_decoded(videos[name]))
    seconds = np.array([f.pts_s for f in frames])
    np.testing.assert_allclose(index.seconds, seconds)
    keys = index.keyframe_pts * float(index.time_base)
    np.testing.assert_allclose(keys, seconds[[f.keyframe for f in frames]])
    assert index.reorders is (name == "bframes")
    assert (index.codec, index.mp4, index.width, index.height) == ("h264", True, 64, 64)
    decoded = VideoIndex.read(videos[name], decode=True)
    np.testing.assert_array_equal(decoded.decoded_pts, index.pts)
    if name == "h264":
        assert len(index.keyframe_pts) > 120 // 10  # the scene cut's keyframe is the packet's flag


def test_segment_index_reads_only_the_gops_around_the_segment(videos: dict[str, Path]) -> None:
    whole = VideoIndex.read(videos["h264"])
    seg = VideoSegment(key="v", path=videos["h264"], start_s=50 / FPS, stop_s=70 / FPS, fps=FPS)
    part = VideoIndex.read(videos["h264"], segment=seg)
    assert part.frames < whole.frames and part.packet_keyframe[0]
    assert part.count_within(*seg.window) == whole.count_within(*seg.window) == seg.frames == 20
    inside = part.packet_pts[part.within(*seg.window)]
    np.testing.assert_array_equal(inside, whole.pts[50:70])
    assert part.bytes_within(*seg.window) == whole.bytes_within(*seg.window) > 0
    assert part.keyframe_before(int(inside[0])) == whole.keyframe_before(int(inside[0]))


def test_nearest_frame_and_the_packets_to_decode(videos: dict[str, Path]) -> None:
    index = VideoIndex.read(videos["h264"])
    wanted = index.nearest(np.array([12 / FPS, 12.3 / FPS]), tolerance_s=0.5 / FPS)
    assert wanted.tolist() == [index.pts[12]] * 2
    key = index.keyframe_before(int(index.pts[12]))
    assert index.decode_set(wanted) == set(index.pts[np.searchsorted(index.pts, key) : 13].tolist())


def test_cache_keeps_the_recent_indexes_and_pickles(videos: dict[str, Path]) -> None:
    cache = IndexCache(max_entries=1)
    first = cache.get(videos["h264"])
    assert cache.get(videos["h264"]) is first
    cache.get(videos["bframes"])
    assert len(cache) == 1 and cache.get(videos["h264"]) is not first
    clone = pickle.loads(pickle.dumps(cache))
    np.testing.assert_array_equal(clone.get(videos["h264"]).pts, first.pts)


def test_a_truncated_video_names_episode_stream_and_file(videos: dict[str, Path], tmp_path: Path) -> None:
    data = videos["h264"].read_bytes()
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(DecodeError, match="cannot demux video") as err:
        VideoIndex.read(broken, decode=True, episode="ep3", stream="cam")
    assert (err.value.episode, err.value.stream, err.value.file) == ("ep3", "cam", str(broken))
