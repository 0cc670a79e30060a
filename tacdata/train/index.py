"""The numeric index of a tacdata LeRobot dataset, read once through LeRobot's own loaders.

State, action and timestamps of every frame become small numpy arrays (a few bytes per frame,
shared copy-on-write by ``DataLoader`` workers); video frames are never loaded here. The
episode table comes from ``LeRobotDatasetMetadata``, the rows from ``LeRobotDataset``'s
``hf_dataset``, so any dataset LeRobot loads is indexed the same way.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.canvas import CanvasLayout
from tacdata.dataset.features import VideoFeature
from tacdata.dataset.format import DEFAULT_CANVAS_KEY, INFO_FILE, PHASE_FEATURE, is_dataset
from tacdata.dataset.reader import TacdataDataset
from tacdata.errors import DatasetError, TacdataError

__all__ = ["VIEW_PREFIX", "DatasetIndex", "EpisodeInfo", "VideoFeature"]

#: LeRobot's prefix of camera features; upstream names views after these features.
VIEW_PREFIX = "observation.images."


@dataclass(frozen=True)
class EpisodeInfo:
    """One episode: its rows in the dataset and where its frames sit in each video file."""

    index: int
    start: int
    length: int
    videos: Mapping[str, tuple[Path, float]]  # key -> (file, from_timestamp in s)


@dataclass
class DatasetIndex:
    """Everything a training sample needs except pixels.

    Attributes:
        root: Dataset root folder.
        fps: Frame rate in Hz.
        state: ``(N, Ds)`` float32 proprio state per dataset row.
        action: ``(N, Da)`` float32 action per dataset row.
        timestamp: ``(N,)`` float64 row timestamp in seconds (LeRobot's ``frame_index / fps``).
        task_index: ``(N,)`` int64 task of each row.
        tasks: Task index to instruction text.
        episodes: Episode index to its info.
        features: LeRobot feature dicts (``info.json``).
        layout: Canvas layout, or ``None`` for a dataset tacdata did not write.
        canvas_key: The canvas video feature.
        videos: Video features and what each shows.
        state_key: Feature holding the state.
        action_key: Feature holding the action.
        phase: ``(N,)`` int64 phase code per row (``tacdata.phases.Phase``), or ``None`` when
            phases were not written back.
        data_files: The data parquet files, as the format's owner lists them (hashed by
            :meth:`content_hash`).
    """

    root: Path
    fps: float
    state: np.ndarray
    action: np.ndarray
    timestamp: np.ndarray
    task_index: np.ndarray
    tasks: dict[int, str]
    episodes: dict[int, EpisodeInfo]
    features: dict[str, dict[str, Any]]
    layout: CanvasLayout | None
    canvas_key: str
    videos: dict[str, VideoFeature]
    state_key: str
    action_key: str
    phase: np.ndarray | None = None
    data_files: tuple[Path, ...] = ()

    @classmethod
    def open(
        cls,
        root: Path,
        *,
        repo_id: str | None = None,
        state_key: str = "observation.state",
        action_key: str = "action",
        canvas_key: str | None = None,
        require_canvas: bool = True,
    ) -> DatasetIndex:
        """Index a local dataset offline (``HF_HUB_OFFLINE`` is set if unset).

        With ``require_canvas=False`` a dataset without a canvas video (any LeRobot v3.0
        dataset) is indexed too; ``canvas_key`` is then ``""``.

        Raises:
            DatasetError: The dataset does not load, or lacks the state, action or canvas feature.
        """
        root = Path(root)
        os.environ.setdefault("HF_HUB_OFFLINE", "1")
        if not is_dataset(root):
            raise DatasetError(
                f"no {INFO_FILE}: not a LeRobot dataset (make one with `tacdata ingest`)", file=root
            )
        owner = TacdataDataset.open(root)
        try:
            from tacdata.dataset import lerobot

            ds = lerobot.load_dataset(root, repo_id=repo_id, video_backend="pyav")
        except TacdataError:
            raise
        except Exception as exc:  # LeRobot raises many unrelated types on a broken dataset
            raise DatasetError(
                f"LeRobot cannot load the dataset ({exc!r}); run `tacdata check`", file=root
            ) from exc
        features = dict(ds.meta.features)
        for key in (state_key, action_key):
            if key not in features:
                raise DatasetError(
                    f"feature {key!r} not in the dataset (features: {', '.join(sorted(features))}); "
                    "pass state_key=/action_key= (`--state-key/--action-key` on the command line)",
                    file=root / INFO_FILE,
                )
        table = ds.hf_dataset.data
        rows = _column(table, "index").astype(np.int64)
        order = np.argsort(rows, kind="stable")
        if not np.array_equal(rows[order], np.arange(len(rows))):
            raise DatasetError(
                "dataset rows are not numbered 0..N-1; run `tacdata check`", file=root / "data"
            )
        state = _column(table, state_key)[order].astype(np.float32)
        action = _column(table, action_key)[order].astype(np.float32)
        timestamp = _column(table, "timestamp")[order].astype(np.float32).astype(np.float64)
        task_index = _column(table, "task_index")[order].astype(np.int64)
        phase = None
        if PHASE_FEATURE in features:
            phase = _column(table, PHASE_FEATURE).reshape(len(rows), -1)[order, 0].astype(np.int64)
        tasks = {
            int(i): str(name)
            for name, i in zip(ds.meta.tasks.index, ds.meta.tasks["task_index"], strict=True)
        }
        layout, videos = owner.layout, owner.videos
        key = canvas_key or owner.canvas_key or DEFAULT_CANVAS_KEY
        if key not in videos and not require_canvas:
            key = ""
        elif key not in videos:
            raise DatasetError(
                f"video feature {key!r} not in the dataset (video features: "
                f"{', '.join(sorted(videos)) or 'none'})",
                file=root / INFO_FILE,
            )
        infos = _episodes(owner)
        return cls(
            root=root,
            fps=float(ds.meta.fps),
            state=state,
            action=action,
            timestamp=timestamp,
            task_index=task_index,
            tasks=tasks,
            episodes=infos,
            features=features,
            layout=layout,
            canvas_key=key,
            videos=videos,
            state_key=state_key,
            action_key=action_key,
            phase=phase,
            data_files=tuple(owner.data_paths()),
        )

    def names(self, key: str) -> list[str] | None:
        """Per-dimension names of a vector feature, when the dataset has them."""
        names = self.features.get(key, {}).get("names")
        if isinstance(names, Mapping):
            names = next(iter(names.values()), None)
        return [str(n) for n in names] if isinstance(names, list) else None

    def tactile_features(self) -> list[VideoFeature]:
        """Stored tactile video features (not the canvas), in layout order where known."""
        tac = [v for v in self.videos.values() if v.kind == "tactile"]
        if self.layout is not None:
            order = {t.source: i for i, t in enumerate(self.layout.tiles)}
            tac.sort(key=lambda v: order.get(v.source, len(order)))
        return tac

    def content_hash(self) -> str:
        """SHA-256 over the data parquet files and ``meta/info.json`` (what statistics depend on).

        The data files are the ones the format's owner listed when the index was opened.
        """
        digest = hashlib.sha256()
        files = [*self.data_files, self.root / INFO_FILE]
        for path in files:
            digest.update(str(path.relative_to(self.root)).encode())
            with path.open("rb") as fh:
                digest.update(hashlib.file_digest(fh, "sha256").digest())
        return digest.hexdigest()


def _column(table: Any, key: str) -> np.ndarray:
    """A column of a pyarrow table as numpy (fixed-size lists become 2-D)."""
    import pyarrow as pa

    col = table.column(key).combine_chunks()
    values: np.ndarray
    if pa.types.is_fixed_size_list(col.type):
        values = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
    elif pa.types.is_list(col.type):
        values = np.asarray(col.to_pylist())
    else:
        values = col.to_numpy(zero_copy_only=False)
    return values


def _episodes(owner: TacdataDataset) -> dict[int, EpisodeInfo]:
    infos: dict[int, EpisodeInfo] = {}
    for ep in owner.episodes:
        files: dict[str, tuple[Path, float]] = {}
        for key in owner.videos:
            where = owner.segment(ep, key)
            files[key] = (where.path, where.start_s)
        infos[ep.index] = EpisodeInfo(ep.index, ep.start, ep.length, files)
    return infos
