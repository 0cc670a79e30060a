"""Append staged episodes to a tacdata dataset through its owner, :mod:`tacdata.dataset`.

The dataset is created by ``LeRobotDataset.create`` on the first episode (video shapes come
from it) or opened by LeRobot's constructor; rows, videos, metadata and stats are written by
LeRobot's writer code (:class:`~tacdata.dataset.writer.TacdataWriter`). This module only turns
a :class:`StagedEpisode` into the owner's :class:`~tacdata.dataset.writer.NewEpisode` and
refuses episodes that do not fit the dataset.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

import tacdata
from tacdata.dataset.format import BOOKKEEPING_FEATURES
from tacdata.dataset.provenance import EpisodeProvenance
from tacdata.dataset.reader import TacdataDataset
from tacdata.dataset.writer import NewEpisode, TacdataWriter, dataset_features
from tacdata.errors import DatasetError
from tacdata.ingest.appendable import APPEND_DEFAULTS
from tacdata.ingest.episode import StagedEpisode
from tacdata.ingest.options import VideoFeature
from tacdata.ingest.stats import reduce_video_stats
from tacdata.schema import RigSchema

__all__ = ["DatasetWriter", "lerobot_features"]


def lerobot_features(
    schema: RigSchema, videos: list[VideoFeature], shapes: dict[str, tuple[int, int]]
) -> dict[str, dict[str, Any]]:
    """LeRobot's ``features`` of the dataset a schema and video shapes ``(h, w)`` give."""
    numeric: dict[str, dict[str, Any]] = {}
    for key, spec in schema.features.items():
        base = schema.features[spec.shift.of] if spec.shift is not None else spec
        numeric[key] = {"dtype": spec.dtype, "shape": (len(base.columns),), "names": base.names}
    shaped = [replace(v, shape=shapes[v.key]) for v in videos]
    layout = schema.canvas_layout if schema.has_canvas else None
    return dataset_features(numeric, shaped, layout=layout, schema=schema.to_dict())


class DatasetWriter:
    """Open (or, on the first episode, create) the dataset at ``root`` and append staged episodes.

    Args:
        root: Dataset folder (a transaction's working copy; may not exist yet).
        schema: The rig schema (features, fps, robot type).
        videos: The dataset's video features.
        repo_id: LeRobot repo id.
    """

    def __init__(self, root: Path, *, schema: RigSchema, videos: list[VideoFeature], repo_id: str) -> None:
        self.root = Path(root)
        self.schema = schema
        self.videos = videos
        self.repo_id = repo_id
        self._writer: TacdataWriter | None = None
        if self.root.exists():
            self._writer = TacdataWriter.open(self.root, repo_id=repo_id)

    @property
    def ingested_hashes(self) -> set[str]:
        """Source hashes of every episode in the dataset whose provenance is kept."""
        if self._writer is None or not self._writer.episodes:
            return set()
        return TacdataDataset.open(self.root).source_hashes()

    def check_compatible(self, staged: StagedEpisode) -> None:
        """Raise when ``staged`` does not fit the dataset's features (shape, keys)."""
        if self._writer is None:
            return
        have = self._writer.features
        shapes = {k: (v.height, v.width) for k, v in staged.videos.items()}
        want = lerobot_features(self.schema, self.videos, shapes)
        for key, ft in want.items():
            if key not in have:
                raise DatasetError(
                    f"the dataset has no feature {key!r}; it was written with other options or "
                    "schema (append with the same ones, or use --overwrite / another --out)",
                    file=self.root,
                    episode=staged.source_id,
                )
            if tuple(have[key]["shape"]) != tuple(ft["shape"]) or have[key]["dtype"] != ft["dtype"]:
                raise DatasetError(
                    f"feature {key!r} is {have[key]['dtype']} {tuple(have[key]['shape'])} in the dataset "
                    f"but {ft['dtype']} {tuple(ft['shape'])} in this episode",
                    file=self.root,
                    episode=staged.source_id,
                )
        extra = sorted(set(have) - set(want) - BOOKKEEPING_FEATURES - set(APPEND_DEFAULTS))
        if extra:
            raise DatasetError(
                f"the dataset has features this run does not write ({', '.join(extra)}); append with the "
                "same schema and options, or use --overwrite",
                file=self.root,
            )

    def append(self, staged: StagedEpisode) -> int:
        """Append one staged episode; returns its episode index."""
        if self._writer is None:
            shapes = {k: (v.height, v.width) for k, v in staged.videos.items()}
            self._writer = TacdataWriter.create(
                self.root,
                repo_id=self.repo_id,
                fps=self.schema.fps,
                robot_type=self.schema.robot_type,
                features=lerobot_features(self.schema, self.videos, shapes),
            )
        self.check_compatible(staged)
        filled = self._filled(staged.length)
        episode = NewEpisode(
            task=staged.task,
            length=staged.length,
            columns={**filled, **staged.features},
            no_episode_stats=frozenset(filled),
            videos={k: v.path for k, v in staged.videos.items()},
            video_stats={k: reduce_video_stats(np.load(v.samples)) for k, v in staged.videos.items()},
            provenance=EpisodeProvenance(
                source_id=staged.source_id,
                source_root=staged.source_root,
                source_hash=staged.source_hash,
                task=staged.task,
                files=staged.files,
                alignment=staged.alignment,
                video_modes={k: v.mode for k, v in staged.videos.items()},
                warnings=staged.warnings,
                tacdata_version=tacdata.__version__,
            ),
        )
        return self._writer.append(episode)

    def _filled(self, n: int) -> dict[str, np.ndarray]:
        """Columns of the dataset no ingest writes (a write-back's), at their append defaults."""
        have = self._writer.features if self._writer is not None else {}
        filled = {}
        for key, value in APPEND_DEFAULTS.items():
            if key in have:
                shape = tuple(have[key]["shape"])
                rows = (n,) if shape == (1,) else (n, *shape)  # LeRobot stores (1,) as a scalar column
                filled[key] = np.full(rows, value, dtype=have[key]["dtype"])
        return filled

    def finalize(self) -> None:
        """Close LeRobot's writers (parquet footers)."""
        if self._writer is not None:
            self._writer.finalize()

    @property
    def episodes(self) -> int:
        """Episodes in the dataset so far."""
        return 0 if self._writer is None else self._writer.episodes
