"""Episode segments of shared LeRobot v3.0 video files: the half-frame rule and windowed decoding."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest

from tacdata.dataset.meta import read_meta
from tacdata.errors import DatasetError, DecodeError
from tacdata.video import DecodedFrame, VideoSegment, iter_decoded, iter_segment, video_segment

INFO = {"fps": 4, "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"}
KEY = "observation.images.canvas"


def _row(**extra: object) -> dict[str, object]:
    row = {
        "episode_index": 2,
        f"videos/{KEY}/chunk_index": 0,
        f"videos/{KEY}/file_index": 1,
        f"videos/{KEY}/from_timestamp": 1.0,
        f"videos/{KEY}/to_timestamp": 2.0,
    }
    return {**row, **extra}


def test_half_frame_rule_at_both_edges(tmp_path: Path) -> None:
    seg = video_segment(tmp_path, INFO, _row(), KEY)
    assert seg == VideoSegment(KEY, tmp_path / f"videos/{KEY}/chunk-000/file-001.mp4", 1.0, 2.0, 4.0)
    assert seg.window == (0.875, 1.875)  # half a frame (0.125 s at 4 Hz) before from/to
    assert seg.contains(0.875) and not seg.contains(np.nextafter(0.875, 0))
    assert seg.contains(np.nextafter(1.875, 0)) and not seg.contains(1.875)
    assert video_segment(tmp_path, INFO, _row(), KEY, fps=8).window == (0.9375, 1.9375)


@pytest.mark.parametrize(
    ("row", "column"),
    [
        (_row(**{f"videos/{KEY}/to_timestamp": None}), "float()"),
        ({k: v for k, v in _row().items() if "chunk_index" not in k}, "chunk_index"),
    ],
)
def test_a_row_without_the_feature_names_episode_feature_and_file(
    tmp_path: Path, row: dict[str, object], column: str
) -> None:
    with pytest.raises(DatasetError, match="no video location") as err:
        video_segment(tmp_path, INFO, row, KEY)
    assert err.value.episode == "episode_000002" and err.value.stream == KEY
    assert err.value.file == str(tmp_path / "meta" / "episodes") and column in err.value.message


def test_info_without_video_path_is_a_dataset_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="video_path or fps"):
        video_segment(tmp_path, {"fps": 30}, _row(), KEY)


def test_a_missing_file_is_a_decode_error(tmp_path: Path) -> None:
    seg = video_segment(tmp_path, INFO, _row(), KEY)
    with pytest.raises(DecodeError, match="missing, corrupt or truncated") as err:
        next(iter_segment(seg, episode="episode_000002"))
    assert err.value.stream == KEY and err.value.file == str(seg.path)


def _frames(frames: Iterable[DecodedFrame]) -> list[tuple[float, bool, str]]:
    """``(pts_s, keyframe, pixel digest)`` per frame: pixels compared without holding them all."""
    return [
        (f.pts_s, f.keyframe, hashlib.blake2b(f.image.tobytes(), digest_size=16).hexdigest())
        for f in frames
        if f.pts_s is not None
    ]


def test_segments_of_a_shared_file_decode_exactly_their_episode(full_dataset: tuple[Path, object]) -> None:
    root, _ = full_dataset
    meta = read_meta(root)
    assert len(meta.episodes) == 3
    shared = 0
    for key in meta.video_keys:  # the canvas and visual views share one file, copied tactile views not
        segments = [video_segment(root, meta.info, row, key) for row in meta.episodes]
        shared += len({s.path for s in segments}) == 1
        wholes = {p: _frames(iter_decoded(p, threads=False)) for p in {s.path for s in segments}}
        for row, seg in zip(meta.episodes, segments, strict=True):
            whole = wholes[seg.path]
            frames = list(iter_segment(seg, threads=False))
            assert [f.index for f in frames] == list(range(row["length"])), (key, row["episode_index"])
            inside = [(t - seg.start_s, k, d) for t, k, d in whole if seg.contains(t)]
            assert _frames(frames) == inside, (key, row["episode_index"])
    assert shared >= 2
