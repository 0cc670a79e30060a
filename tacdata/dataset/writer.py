"""``TacdataWriter``: create a tacdata dataset, or open one, and append finished episodes.

The dataset is made by LeRobot's own ``LeRobotDataset.create`` (or opened by its constructor)
and every file is written by LeRobot's writer code (:mod:`tacdata.dataset.lerobot`); tacdata's
facts go where LeRobot's tools keep them (:mod:`tacdata.dataset.format`).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tacdata.canvas import CanvasLayout
from tacdata.dataset.features import VideoFeature, VideoKind
from tacdata.dataset.format import FEATURE_ENTRY, FORMAT_VERSION, anchor_key
from tacdata.dataset.provenance import EpisodeProvenance
from tacdata.errors import DatasetError

if TYPE_CHECKING:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

__all__ = ["NewEpisode", "TacdataWriter", "dataset_features"]

_VIDEO_NAMES = ["height", "width", "channels"]


@dataclass(frozen=True)
class NewEpisode:
    """A finished episode, ready to append.

    Attributes:
        task: Its task text.
        length: Rows (frames).
        columns: Each numeric feature as an ``(length, D)`` array.
        videos: Each video feature's encoded MP4 (``length`` frames; copied, never moved).
        video_stats: Each video feature's statistics (LeRobot's per-episode image stats).
        provenance: Where it came from.
        no_episode_stats: Columns left out of the episode's statistics.
    """

    task: str
    length: int
    columns: Mapping[str, np.ndarray] = field(repr=False)
    videos: Mapping[str, Path]
    video_stats: Mapping[str, dict[str, Any]] = field(repr=False)
    provenance: EpisodeProvenance
    no_episode_stats: frozenset[str] = frozenset()


def dataset_features(
    numeric: Mapping[str, dict[str, Any]],
    videos: Sequence[VideoFeature],
    *,
    layout: CanvasLayout | None,
    schema: Mapping[str, Any],
) -> dict[str, dict[str, Any]]:
    """LeRobot's ``features`` of a tacdata dataset, tacdata's entries included.

    Every video feature's entry describes it; the canvas feature's also holds the layout. The
    rig schema goes into the entry of one anchor feature (:func:`~tacdata.dataset.format.anchor_key`):
    the canvas, else the first video feature, else the first numeric one.

    Args:
        numeric: LeRobot feature dicts of the numeric features.
        videos: The video features, shapes known.
        layout: The canvas layout (``None``: a rig without a canvas).
        schema: The rig schema document.
    """
    features = {k: dict(v) for k, v in numeric.items()}
    for v in videos:
        if v.shape is None:
            raise DatasetError(f"video feature {v.key} has no shape yet", stream=v.key)
        entry = v.entry()
        if v.kind is VideoKind.CANVAS:
            if layout is None:
                raise DatasetError(f"canvas feature {v.key} without a layout", stream=v.key)
            entry["layout"] = layout.to_dict()
        features[v.key] = {
            "dtype": "video",
            "shape": (v.height, v.width, 3),
            "names": list(_VIDEO_NAMES),
            FEATURE_ENTRY: entry,
        }
    anchor = anchor_key(features)
    if anchor is None:
        raise DatasetError("a dataset needs at least one feature besides LeRobot's bookkeeping columns")
    entry = features[anchor].setdefault(FEATURE_ENTRY, {"format": FORMAT_VERSION})
    entry["schema"] = dict(schema)
    return features


class TacdataWriter:
    """Appends episodes to one dataset; call :meth:`finalize` to make them loadable.

    Build it with :meth:`create` (a new dataset) or :meth:`open` (an existing one).
    """

    def __init__(self, ds: LeRobotDataset) -> None:
        self._ds = ds
        self.root = Path(ds.root)

    @classmethod
    def create(
        cls,
        root: Path,
        *,
        repo_id: str,
        fps: int,
        robot_type: str | None,
        features: dict[str, dict[str, Any]],
    ) -> TacdataWriter:
        """A new dataset at ``root`` (which must not exist) with ``features`` (:func:`dataset_features`)."""
        from tacdata.dataset import lerobot

        return cls(
            lerobot.create_dataset(root, repo_id=repo_id, fps=fps, features=features, robot_type=robot_type)
        )

    @classmethod
    def open(cls, root: Path, *, repo_id: str) -> TacdataWriter:
        """The existing dataset at ``root``, to append to.

        Raises:
            DatasetError: LeRobot cannot open it.
        """
        from tacdata.dataset import lerobot

        return cls(lerobot.open_for_append(Path(root), repo_id=repo_id))

    @property
    def features(self) -> dict[str, dict[str, Any]]:
        """The dataset's LeRobot features."""
        return dict(self._ds.meta.features)

    @property
    def episodes(self) -> int:
        """Episodes in the dataset so far."""
        return int(self._ds.meta.total_episodes)

    def append(self, episode: NewEpisode) -> int:
        """Append one episode (rows, videos, metadata and provenance); returns its index."""
        from tacdata.dataset import lerobot

        ds = self._ds
        n = episode.length
        index = int(ds.meta.total_episodes)
        task_index = lerobot.save_task(ds, episode.task)
        rows: dict[str, Any] = {
            "timestamp": (np.arange(n) / ds.fps).astype(np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, index, dtype=np.int64),
            "index": np.arange(ds.meta.total_frames, ds.meta.total_frames + n, dtype=np.int64),
            "task_index": np.full(n, task_index, dtype=np.int64),
        }
        rows.update(episode.columns)
        # Columns without episode stats in the dataset (a write-back's: LeRobot's modify_features
        # writes dataset stats only) get none here either: episode metadata files need one schema.
        numeric = {
            k: v
            for k, v in ds.features.items()
            if v["dtype"] not in ("video", "image") and k not in episode.no_episode_stats
        }
        stats = lerobot.compute_numeric_stats({k: rows[k] for k in numeric}, numeric)
        stats.update({k: dict(v) for k, v in episode.video_stats.items()})
        metadata = lerobot.save_episode_data(ds, rows)
        for key in ds.meta.video_keys:
            metadata.update(self._save_video(key, index, episode.videos[key]))
        metadata.update(episode.provenance.columns())
        lerobot.save_episode_meta(ds, index, n, episode.task, stats, metadata)
        return index

    def _save_video(self, key: str, index: int, staged: Path) -> dict[str, Any]:
        """Hand a copy of a staged video to LeRobot, starting a new file when codec headers differ."""
        from tacdata.dataset import lerobot

        copy = Path(tempfile.mkdtemp(dir=self.root)) / staged.name
        shutil.copyfile(staged, copy)
        current = lerobot.current_video_file(self._ds, key)
        new_file = current is not None and current.is_file() and _extradata(current) != _extradata(copy)
        _ffmpeg_quiet()
        return lerobot.save_episode_video(self._ds, key, index, copy, new_file=new_file)

    def finalize(self) -> None:
        """Close LeRobot's writers (parquet footers are written only then)."""
        self._ds.finalize()


def _ffmpeg_quiet() -> None:
    from tacdata.video.ffmpeg_log import ffmpeg_quiet

    ffmpeg_quiet()


def _extradata(path: Path) -> bytes:
    import av

    with av.open(str(path)) as c:
        ctx = c.streams.video[0].codec_context
        header = f"{ctx.name}:{ctx.width}x{ctx.height}:{ctx.pix_fmt}:".encode()
        extradata = bytes(ctx.extradata or b"")
    return header + extradata
