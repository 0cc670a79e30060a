"""Training-adapter fixtures: a small dataset made by ``tacdata ingest`` from the plug session."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def train_dataset(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two plug episodes ingested with view features: AV1 canvas (GOP 2), HEVC tactile copies."""
    from tacdata.ingest import TactileMode, ingest
    from tacdata.schema import default_schema
    from tacdata.sources.folder.reader import discover_episodes

    episodes = discover_episodes(plug_session)[:2]
    out = tmp_path_factory.mktemp("train") / "dataset"
    ingest(
        episodes,
        schema=default_schema(),
        out=out,
        view_features=True,
        tactile_mode=TactileMode.COPY,
        workers=2,
    )
    return out


@pytest.fixture(scope="session")
def plain_dataset(train_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same dataset without tacdata's metadata (what any LeRobot writer produces)."""
    from tacdata.dataset.format import FEATURE_ENTRY, INFO_FILE

    out = tmp_path_factory.mktemp("plain") / "dataset"
    shutil.copytree(train_dataset, out, ignore=shutil.ignore_patterns("tacdata_train"))
    info = json.loads((out / INFO_FILE).read_text())
    for feature in info["features"].values():
        feature.pop(FEATURE_ENTRY, None)
    (out / INFO_FILE).write_text(json.dumps(info, indent=4))
    return out


#: Camera features of the foreign dataset: LeRobot-style names, tactile ones named "tactile".
FOREIGN_VISUAL = ("observation.images.cam_high", "observation.images.cam_wrist")
FOREIGN_TACTILE = ("observation.images.finger_tactile_left", "observation.images.finger_tactile_right")
#: (source episode, first frame, frames): the first episode starts in contact (onset ~109).
FOREIGN_EPISODES = ((0, 150, 40), (1, 0, 40))


@pytest.fixture(scope="session")
def foreign_dataset(train_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A LeRobot v3.0 dataset written by LeRobot's own recorder (no tacdata canvas or metadata).

    Its per-view frames are the tacdata dataset's view features; episode 0 starts mid-contact,
    episode 1 sits after it in the same video files.
    """
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from tacdata.train import DatasetIndex
    from tacdata.train.decode import FrameDecoder

    src = DatasetIndex.open(train_dataset)
    keys = dict(
        zip(
            (*FOREIGN_VISUAL, *FOREIGN_TACTILE),
            (
                "observation.images.third_view",
                "observation.images.left_wrist_view",
                "observation.images.left_wrist_left_tactile",
                "observation.images.left_wrist_right_tactile",
            ),
            strict=True,
        )
    )
    features: dict[str, dict[str, object]] = {
        key: {
            "dtype": "video",
            "shape": (src.videos[s].height, src.videos[s].width, 3),
            "names": ["height", "width", "channels"],
        }
        for key, s in keys.items()
    }
    dim = src.state.shape[1]
    features["observation.state"] = {"dtype": "float32", "shape": (dim,), "names": None}
    features["action"] = {"dtype": "float32", "shape": (dim,), "names": None}
    out = tmp_path_factory.mktemp("foreign") / "dataset"
    ds = LeRobotDataset.create(
        "local/foreign",
        fps=int(src.fps),
        features=features,
        root=out,
        use_videos=True,
        vcodec="h264",
        video_backend="pyav",
    )
    decoder = FrameDecoder()
    for ep_i, first, n in FOREIGN_EPISODES:
        ep = src.episodes[ep_i]
        rows = np.arange(first, first + n)
        frames = {}
        for key, s in keys.items():
            path, from_ts = ep.videos[s]
            frames[key] = decoder.decode(path, (from_ts + src.timestamp[ep.start + rows]).tolist())
        for k, r in enumerate(rows):
            frame = {key: v[k] for key, v in frames.items()}
            frame["observation.state"] = src.state[ep.start + r]
            frame["action"] = src.action[ep.start + r]
            frame["task"] = src.tasks[int(src.task_index[ep.start + r])]
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return out
