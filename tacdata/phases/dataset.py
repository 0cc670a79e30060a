"""LeRobot v3.0 datasets as episode sources: stored tactile video features and numeric data.

Datasets are read through the format owner, :class:`tacdata.dataset.TacdataDataset` (version,
what each video feature shows, the stored schema, episodes and their video spans). A
:class:`DatasetEpisode` implements the :class:`~tacdata.sources.EpisodeReader` interface over
one episode of a dataset written by ``tacdata ingest``, or of any v3.0 dataset given its
gripper feature and tactile keys (:class:`~tacdata.phases.jobs.DatasetRigOptions`): numeric
features are read from the data parquet through the owner's
:func:`~tacdata.dataset.reader.episode_rows` (frame order, row count checked), videos are
decoded with PyAV inside the episode's span, and keyframe flags come from the decoded frames
themselves.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.dataset import TacdataDataset
from tacdata.dataset.features import TactileMode
from tacdata.dataset.format import INFO_FILE, is_dataset
from tacdata.dataset.reader import episode_rows
from tacdata.errors import DatasetError
from tacdata.phases.jobs import DatasetRigOptions, EpisodeFailure, EpisodeJob, PhaseRig, Plan
from tacdata.schema import GripperSpec, RigSchema, TaskSpec
from tacdata.sources.base import Frame, StreamInfo, StreamKind, Table
from tacdata.video.decode import iter_segment
from tacdata.video.scale import ScaleTo
from tacdata.video.segment import VideoSegment

__all__ = ["DatasetEpisode", "is_dataset", "plan_dataset"]

#: Warn when keyframes at this GOP would drop more than this fraction of candidate frames.
MAX_EXPECTED_DROP = 0.10
#: Columns LeRobot adds to every dataset; never analysed as signals.
_BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")


class DatasetEpisode:
    """One episode of a LeRobot v3.0 dataset, read without loading the dataset class (small
    and picklable: it travels to worker processes).

    Args:
        root: Dataset root.
        index: ``episode_index``.
        length: Rows of the episode.
        fps: Dataset frame rate in Hz.
        features: LeRobot feature entries of ``info.json``.
        data_path: The data parquet holding its rows.
        segments: Its span of each video feature it has.
        task: The episode's task text.
    """

    def __init__(
        self,
        root: Path,
        *,
        index: int,
        length: int,
        fps: float,
        features: Mapping[str, Mapping[str, Any]],
        data_path: Path,
        segments: Mapping[str, VideoSegment],
        task: str,
    ) -> None:
        self._root = Path(root)
        self.index = index
        self.length = length
        self.fps = fps
        self._features = dict(features)
        self._data = data_path
        self._segments = dict(segments)
        self._task = task

    @property
    def episode_id(self) -> str:
        return f"episode_{self.index:06d}"

    @property
    def root(self) -> Path:
        return self._root

    def __repr__(self) -> str:
        return f"DatasetEpisode({self._root}, {self.index})"

    def streams(self) -> list[StreamInfo]:
        out = []
        for key, feat in self._features.items():
            if feat.get("dtype") == "video":
                if key not in self._segments:
                    continue
                kind = StreamKind.TACTILE if "tactile" in key else StreamKind.CAMERA
                out.append(StreamInfo(name=key, kind=kind, path=self._segments[key].path, frames=self.length))
            elif feat.get("dtype") not in ("image", "string") and key not in _BOOKKEEPING:
                out.append(StreamInfo(name=key, kind=StreamKind.TABLE, path=self._data, frames=self.length))
        return out

    def metadata(self) -> dict[str, Any]:
        return {"language_instruction": self._task, "fps": self.fps, "episode_index": self.index}

    def read_table(self, name: str) -> Table:
        feat = self._features.get(name)
        if feat is None or feat.get("dtype") in ("video", "image"):
            have = ", ".join(k for k, f in self._features.items() if f.get("dtype") != "video")
            raise DatasetError(
                f"no numeric feature {name!r} in the dataset (numeric features: {have})",
                episode=self.episode_id,
                stream=name,
                file=self._root / INFO_FILE,
            )
        timed = "timestamp" in self._features
        columns = [name, "frame_index", *(["timestamp"] if timed else [])]
        table = episode_rows(self._data, index=self.index, length=self.length, columns=columns)  # frame order
        values = _as_matrix(table.column(name).to_pylist())
        names = _names(feat, values.shape[1])
        times = None
        if timed:  # LeRobot's per-frame timestamp, seconds from the episode start
            seconds = np.asarray(table.column("timestamp").to_numpy(), dtype=np.float64)
            times = np.round(seconds * 1e9).astype(np.int64)
        return Table(
            name=name, path=self._data, columns={n: values[:, j] for j, n in enumerate(names)}, time_ns=times
        )

    def frame_times_ns(self, name: str) -> np.ndarray | None:
        return None

    def iter_frames(self, name: str, *, threads: bool = True, size: ScaleTo | None = None) -> Iterator[Frame]:
        """Decode the episode's frames of a video feature inside its span."""
        for f in iter_segment(self.video_segment(name), episode=self.episode_id, threads=threads, size=size):
            assert f.pts_s is not None  # iter_segment times every frame
            yield Frame(index=f.index, time_ns=round(f.pts_s * 1e9), image=f.image, keyframe=f.keyframe)

    def source_files(self) -> list[Path]:
        return [self._data, *(s.path for s in self._segments.values())]

    def video_segment(self, key: str) -> VideoSegment:
        """The episode's span of the shared MP4 of a video feature.

        Raises:
            DatasetError: The episode has no such video.
        """
        segment = self._segments.get(key)
        if segment is None:
            raise DatasetError(
                f"the episode has no video feature {key!r} (videos: {', '.join(self._segments) or 'none'})",
                episode=self.episode_id,
                stream=key,
                file=self._root / INFO_FILE,
            )
        return segment


def plan_dataset(
    path: Path, plan: Plan, *, schema: RigSchema | None = None, rig: DatasetRigOptions | None = None
) -> None:
    """Add a dataset's episodes to ``plan``; warn on canvas-only storage and short GOPs.

    ``rig`` names the gripper feature and tactile keys of a dataset tacdata did not write
    (or overrides what the dataset says).

    Raises:
        DatasetError: Not a v3.0 dataset (with LeRobot's converter), no episode metadata, or no
            way to find the gripper.
    """
    ds = TacdataDataset.open(path)
    if schema is None:
        schema = ds.schema
    videos = ds.videos
    tactile = [v.key for v in ds.tactile_features()]
    if rig is not None and rig.tactile:
        unknown = [k for k in rig.tactile if k not in videos]
        if unknown:
            raise DatasetError(
                f"--tactile {', '.join(unknown)}: no such video feature (video features: "
                f"{', '.join(videos) or 'none'})",
                file=path / INFO_FILE,
            )
        tactile = list(rig.tactile)
    if not tactile:
        if videos:
            plan.warnings.append(
                f"{path}: only the canvas/visual videos are stored ({', '.join(videos)}), "
                "no tactile view features; the Q2 analysis needs the tactile views at their own "
                "resolution: re-ingest with per-view features (tactile views copied or re-encoded with "
                "a long GOP), run phases on the raw session, or name the tactile features with "
                "--tactile. Skipped."
            )
        else:
            plan.warnings.append(f"{path}: the dataset stores no video at all; nothing to analyse. Skipped.")
        return
    for key in tactile:
        video = videos[key]
        gop = video.settings.gop if video.settings is not None else None
        if video.mode is not TactileMode.COPY and gop and 2 / gop > MAX_EXPECTED_DROP:
            plan.warnings.append(
                f"{path}: tactile feature {key} was encoded with GOP {gop}, too short for "
                f"keyframe-artifact analysis: removal drops about {min(1.0, 2 / gop):.0%} of frames at "
                "lag 1 (all of them at GOP 2, LeRobot's default). Re-ingest the tactile views with "
                "`copy` or a GOP of 120, or analyse the raw session."
            )
    features = ds.features
    gripper = (
        _named_gripper(features, rig, path)
        if rig is not None and rig.gripper
        else _dataset_gripper(features, schema, path)
    )
    phase_rig = PhaseRig(gripper=gripper, tactile_streams=tuple(tactile), fps=ds.fps, task=TaskSpec())
    for ep in ds.episodes:
        missing = [k for k in tactile if not ds.has_video(ep, k)]
        if missing:
            plan.failures.append(
                EpisodeFailure.of(
                    str(path),
                    ep.episode_id,
                    DatasetError(f"episode metadata lacks the video features {', '.join(missing)}"),
                )
            )
            continue
        episode = DatasetEpisode(
            path,
            index=ep.index,
            length=ep.length,
            fps=ds.fps,
            features=features,
            data_path=ds.data_path(ep),
            segments={k: ds.segment(ep, k) for k in videos if ds.has_video(ep, k)},
            task=ep.task,
        )
        plan.jobs.append(EpisodeJob(source=str(path), reader=episode, task=ep.task, rig=phase_rig))


def _named_gripper(
    features: Mapping[str, Mapping[str, Any]], rig: DatasetRigOptions, path: Path
) -> GripperSpec:
    """The gripper named on the command line: ``FEATURE`` or ``FEATURE:NAME`` (or column number)."""
    assert rig.gripper is not None
    key, _, column = rig.gripper.partition(":")
    feat = features.get(key)
    if feat is None or feat.get("dtype") in ("video", "image", "string"):
        have = ", ".join(k for k, f in features.items() if f.get("dtype") not in ("video", "image"))
        raise DatasetError(
            f"--gripper {rig.gripper}: no numeric feature {key!r} (numeric features: {have})",
            file=path / INFO_FILE,
        )
    shape = feat.get("shape") or [1]
    width = int(np.prod(shape)) if shape else 1
    names = _names(feat, width)
    if not column:
        if width != 1:
            raise DatasetError(
                f"--gripper {rig.gripper}: feature {key!r} has {width} columns ({', '.join(names)}); "
                f"name one as {key}:NAME",
                file=path / INFO_FILE,
            )
        column = names[0]
    elif column not in names:
        if column.isdigit() and int(column) < width:
            column = names[int(column)]
        else:
            raise DatasetError(
                f"--gripper {rig.gripper}: feature {key!r} has no column {column!r} "
                f"(columns: {', '.join(names)})",
                file=path / INFO_FILE,
            )
    return GripperSpec(stream=key, key=key, column=column, unit="m", scale_to_m=rig.gripper_scale_to_m)


def _dataset_gripper(
    features: Mapping[str, Mapping[str, Any]], schema: RigSchema | None, path: Path
) -> GripperSpec:
    """Where the gripper width is stored in the dataset, from the schema's feature columns."""
    if schema is not None and schema.gripper_spec is not None:
        g = schema.gripper
        for feature in schema.numeric_features:
            for col in feature.columns:
                if col.stream == g.stream and col.column == g.column and feature.key in features:
                    if col.offset != 0.0:
                        raise DatasetError(
                            f"gripper column {feature.key}.{col.name} has an offset; phases needs "
                            "width = stored / scale",
                            file=path / INFO_FILE,
                        )
                    return GripperSpec(
                        stream=feature.key,
                        key=feature.key,
                        column=col.name,
                        unit=g.unit,
                        scale_to_m=g.scale_to_m / col.scale,
                    )
    state = features.get("observation.state", {})
    names = state.get("names")
    if isinstance(names, list) and "gripper" in names:
        return GripperSpec(
            stream="observation.state", key="observation.state", column="gripper", unit="m", scale_to_m=1.0
        )
    raise DatasetError(
        "cannot find the gripper width in the dataset: no stored tacdata schema maps it to a feature "
        "and observation.state has no `gripper` name; name it with --gripper FEATURE:NAME (or pass "
        "--schema)",
        file=path / INFO_FILE,
    )


def _as_matrix(values: list[Any]) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    return arr.reshape(len(values), -1)


def _names(feature: Mapping[str, Any], width: int) -> list[str]:
    names = feature.get("names")
    if isinstance(names, dict):
        names = next(iter(names.values()), None)
    if isinstance(names, list) and len(names) == width and all(isinstance(n, str) for n in names):
        return names
    return [str(j) for j in range(width)]
