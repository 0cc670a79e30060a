"""The tacdata frame decoder returns exactly LeRobot's pyav frames for the same timestamps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.video_utils import decode_video_frames

from tacdata.errors import DatasetError, DecodeError
from tacdata.train import DatasetIndex, FrameDecoder, LeRobotFrameDecoder


def _requests(
    index: DatasetIndex, key: str, rng: np.random.Generator, n: int
) -> list[tuple[Path, list[float]]]:
    """Random sample-like timestamp sets (strided, padded repeats, unsorted) over all episodes."""
    out = []
    for _ in range(n):
        ep = index.episodes[int(rng.choice(list(index.episodes)))]
        path, from_ts = ep.videos[key]
        t = int(rng.integers(0, ep.length))
        rows = np.minimum(t + 4 * np.arange(13), ep.length - 1)
        extra = rng.integers(t, min(ep.length, t + 48), size=4)  # Stage-2 offsets
        rows = np.concatenate([rows, extra])
        out.append((path, [from_ts + float(index.timestamp[ep.start + r]) for r in rows]))
    return out


@pytest.mark.parametrize(
    "key",
    [
        "observation.images.canvas",
        "observation.images.left_wrist_left_tactile",
        "observation.images.third_view",
    ],
)
def test_frames_identical_to_lerobot_pyav(train_dataset: Path, key: str) -> None:
    index = DatasetIndex.open(train_dataset)
    decoder = FrameDecoder()
    rng = np.random.default_rng(0)
    for path, times in _requests(index, key, rng, 12):
        ours = decoder.decode(path, times)
        ref = decode_video_frames(path, times, 1e-4, "pyav")  # float32 [N, 3, H, W] in [0, 1]
        assert ours.dtype == np.uint8 and ours.shape[0] == len(times)
        assert torch.equal(torch.from_numpy(ours).permute(0, 3, 1, 2).float() / 255, ref)


def test_lerobot_adapter_matches(train_dataset: Path) -> None:
    index = DatasetIndex.open(train_dataset)
    path, times = _requests(index, "observation.images.canvas", np.random.default_rng(1), 1)[0]
    np.testing.assert_array_equal(
        LeRobotFrameDecoder().decode(path, times), FrameDecoder().decode(path, times)
    )


def test_long_gop_stream_decodes_few_packets_per_request(train_dataset: Path) -> None:
    index = DatasetIndex.open(train_dataset)
    ep = index.episodes[0]
    path, from_ts = ep.videos["observation.images.canvas"]
    decoder = FrameDecoder()
    times = [from_ts + float(index.timestamp[ep.start + r]) for r in range(0, 49, 4)]
    decoder.decode(path, times)
    assert decoder.decoded <= 26  # GOP 2: each wanted frame costs at most itself and its keyframe


def test_time_outside_the_video(train_dataset: Path) -> None:
    index = DatasetIndex.open(train_dataset)
    path, _ = index.episodes[0].videos["observation.images.canvas"]
    with pytest.raises(DatasetError, match=r"no frame within 0.0001s of t=999.0000s"):
        FrameDecoder().decode(path, [0.0, 999.0])


def test_decoder_survives_pickling(train_dataset: Path) -> None:
    import pickle

    index = DatasetIndex.open(train_dataset)
    path, _ = index.episodes[0].videos["observation.images.canvas"]
    decoder = FrameDecoder()
    first = decoder.decode(path, [0.0])
    clone = pickle.loads(pickle.dumps(decoder))
    np.testing.assert_array_equal(clone.decode(path, [0.0]), first)


def test_a_broken_video_is_a_decode_error_naming_the_file(train_dataset: Path, tmp_path: Path) -> None:
    index = DatasetIndex.open(train_dataset)
    path, _ = index.episodes[0].videos["observation.images.canvas"]
    broken = tmp_path / "canvas.mp4"
    broken.write_bytes(b"\0" * 4096 + path.read_bytes()[4096:])  # its header overwritten
    with pytest.raises(DecodeError, match=r"cannot demux video \(.+\); the file is missing") as err:
        FrameDecoder().decode(broken, [0.0])
    assert err.value.file == str(broken)
