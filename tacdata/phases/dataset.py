"""LeRobot v3.0 datasets as episode sources: stored tactile video features and numeric data.

A :class:`DatasetEpisode` implements the :class:`~tacdata.sources.EpisodeReader` interface
over one episode of a dataset written by ``tacdata ingest`` (or any v3.0 dataset with
``tactile`` video features): numeric features are read from the data parquet, videos are
decoded with PyAV between the episode's ``from_timestamp`` and ``to_timestamp``, and keyframe
flags come from the decoded frames themselves.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.errors import DatasetError
from tacdata.phases.jobs import DatasetRigOptions, EpisodeFailure, EpisodeJob, PhaseRig, Plan
from tacdata.schema import GripperSpec, RigSchema, TaskSpec, schema_from_dict
from tacdata.sources.base import Frame, StreamInfo, StreamKind, Table
from tacdata.video.decode import iter_segment
from tacdata.video.scale import ScaleTo
from tacdata.video.segment import VideoSegment, video_segment

__all__ = ["DatasetEpisode", "is_dataset", "plan_dataset"]

INFO_FILE = Path("meta") / "info.json"
TACDATA_FILE = Path("meta") / "tacdata.json"
#: Warn when keyframes at this GOP would drop more than this fraction of candidate frames.
MAX_EXPECTED_DROP = 0.10


def is_dataset(path: Path) -> bool:
    """Whether ``path`` is a LeRobot dataset root (it holds ``meta/info.json``)."""
    return (Path(path) / INFO_FILE).is_file()


class DatasetEpisode:
    """One episode of a LeRobot v3.0 dataset, read without loading the dataset class.

    Args:
        root: Dataset root.
        info: Parsed ``meta/info.json``.
        row: The episode's row of ``meta/episodes`` (plain values).
        task: The episode's task text.
    """

    def __init__(self, root: Path, *, info: dict[str, Any], row: dict[str, Any], task: str) -> None:
        self._root = Path(root)
        self._info = info
        self._row = row
        self._task = task
        self.index = int(row["episode_index"])

    @property
    def episode_id(self) -> str:
        return f"episode_{self.index:06d}"

    @property
    def root(self) -> Path:
        return self._root

    def __repr__(self) -> str:
        return f"DatasetEpisode({self._root}, {self.index})"

    @property
    def fps(self) -> float:
        """Dataset frame rate in Hz."""
        return float(self._info["fps"])

    @property
    def length(self) -> int:
        """Rows of the episode."""
        return int(self._row["length"])

    def streams(self) -> list[StreamInfo]:
        out = []
        for key, feat in self._info["features"].items():
            if feat.get("dtype") == "video":
                if f"videos/{key}/chunk_index" not in self._row:
                    continue
                kind = StreamKind.TACTILE if "tactile" in key else StreamKind.CAMERA
                out.append(StreamInfo(name=key, kind=kind, path=self._segment(key).path, frames=self.length))
            elif feat.get("dtype") not in ("image", "string"):
                out.append(
                    StreamInfo(name=key, kind=StreamKind.TABLE, path=self._data_path(), frames=self.length)
                )
        return out

    def metadata(self) -> dict[str, Any]:
        return {"language_instruction": self._task, "fps": self.fps, "episode_index": self.index}

    def read_table(self, name: str) -> Table:
        import pyarrow.parquet as pq

        feat = self._info["features"].get(name)
        if feat is None or feat.get("dtype") in ("video", "image"):
            have = ", ".join(k for k, f in self._info["features"].items() if f.get("dtype") != "video")
            raise DatasetError(
                f"no numeric feature {name!r} in the dataset (numeric features: {have})",
                episode=self.episode_id,
                stream=name,
                file=self._root / INFO_FILE,
            )
        path = self._data_path()
        timed = "timestamp" in self._info["features"]
        columns = [name, "frame_index", *(["timestamp"] if timed else [])]
        try:
            table = pq.read_table(path, columns=columns, filters=[("episode_index", "==", self.index)])
        except (OSError, ValueError) as exc:  # pyarrow raises ArrowInvalid (a ValueError) on bad files
            raise DatasetError(
                f"cannot read data parquet ({exc})", episode=self.episode_id, file=path
            ) from exc
        order = np.argsort(table.column("frame_index").to_numpy())
        values = _as_matrix(table.column(name).to_pylist())[order]
        names = _names(feat, values.shape[1])
        times = None
        if timed:  # LeRobot's per-frame timestamp, seconds from the episode start
            seconds = np.asarray(table.column("timestamp").to_numpy(), dtype=np.float64)[order]
            times = np.round(seconds * 1e9).astype(np.int64)
        return Table(
            name=name, path=path, columns={n: values[:, j] for j, n in enumerate(names)}, time_ns=times
        )

    def frame_times_ns(self, name: str) -> np.ndarray | None:
        return None

    def iter_frames(self, name: str, *, threads: bool = True, size: ScaleTo | None = None) -> Iterator[Frame]:
        """Decode the episode's frames of a video feature between its from/to timestamps."""
        segment = self._segment(name)
        for f in iter_segment(segment, episode=self.episode_id, threads=threads, size=size):
            assert f.pts_s is not None  # iter_segment times every frame
            yield Frame(index=f.index, time_ns=round(f.pts_s * 1e9), image=f.image, keyframe=f.keyframe)

    def source_files(self) -> list[Path]:
        return [self._data_path(), *(s.path for s in self.streams() if s.kind is not StreamKind.TABLE)]

    def _data_path(self) -> Path:
        rel = self._info["data_path"].format(
            chunk_index=int(self._row["data/chunk_index"]), file_index=int(self._row["data/file_index"])
        )
        return self._root / rel

    def video_segment(self, key: str) -> VideoSegment:
        """The episode's span of the shared MP4 of a video feature."""
        return video_segment(self._root, self._info, self._row, key)

    _segment = video_segment


def plan_dataset(
    path: Path, plan: Plan, *, schema: RigSchema | None = None, rig: DatasetRigOptions | None = None
) -> None:
    """Add a dataset's episodes to ``plan``; warn on canvas-only storage and short GOPs.

    ``rig`` names the gripper feature and tactile keys of a dataset tacdata did not write
    (or overrides what its ``meta/tacdata.json`` says).

    Raises:
        DatasetError: Not a v3.0 dataset, no episode metadata, or no way to find the gripper.
    """
    info = _read_json(path / INFO_FILE)
    version = str(info.get("codebase_version", "?"))
    if version != "v3.0":
        raise DatasetError(
            f"phases reads LeRobot v3.0 datasets, this one is {version}; convert it with "
            "lerobot's convert_dataset_v21_to_v30 first",
            file=path / INFO_FILE,
        )
    extra = _read_json(path / TACDATA_FILE) if (path / TACDATA_FILE).is_file() else {}
    if schema is None and isinstance(extra.get("schema"), dict):
        schema = schema_from_dict(extra["schema"], file=path / TACDATA_FILE)
    videos: dict[str, dict[str, Any]] = dict(extra.get("video_features") or {})
    tactile = [k for k, v in videos.items() if v.get("kind") == "tactile"] or [
        k for k, f in info["features"].items() if f.get("dtype") == "video" and "tactile" in k
    ]
    if rig is not None and rig.tactile:
        unknown = [k for k in rig.tactile if info["features"].get(k, {}).get("dtype") != "video"]
        if unknown:
            have = ", ".join(k for k, f in info["features"].items() if f.get("dtype") == "video") or "none"
            raise DatasetError(
                f"--tactile {', '.join(unknown)}: no such video feature (video features: {have})",
                file=path / INFO_FILE,
            )
        tactile = list(rig.tactile)
    if not tactile:
        video_keys = [k for k, f in info["features"].items() if f.get("dtype") == "video"]
        if any(v.get("kind") == "canvas" for v in videos.values()) or video_keys:
            plan.warnings.append(
                f"{path}: only the canvas/visual videos are stored ({', '.join(video_keys) or 'none'}), "
                "no tactile view features; the Q2 analysis needs the tactile views at their own "
                "resolution: re-ingest with per-view features (tactile views copied or re-encoded with "
                "a long GOP) or run phases on the raw session. Skipped."
            )
        else:
            plan.warnings.append(f"{path}: the dataset stores no video at all; nothing to analyse. Skipped.")
        return
    for key in tactile:
        gop = videos.get(key, {}).get("gop")
        copied = videos.get(key, {}).get("mode") == "copy"
        if not copied and isinstance(gop, int) and gop > 0 and 2 / gop > MAX_EXPECTED_DROP:
            plan.warnings.append(
                f"{path}: tactile feature {key} was encoded with GOP {gop}, too short for "
                f"keyframe-artifact analysis: removal drops about {min(1.0, 2 / gop):.0%} of frames at "
                "lag 1 (all of them at GOP 2, LeRobot's default). Re-ingest the tactile views with "
                "`copy` or a GOP of 120, or analyse the raw session."
            )
    gripper = (
        _named_gripper(info, rig, path)
        if rig is not None and rig.gripper
        else _dataset_gripper(info, schema, path)
    )
    phase_rig = PhaseRig(
        gripper=gripper, tactile_streams=tuple(tactile), fps=float(info["fps"]), task=TaskSpec()
    )
    for row in _episode_rows(path):
        tasks = row.get("tasks") or []
        task = str(tasks[0]) if len(tasks) else ""
        episode = DatasetEpisode(path, info=info, row=row, task=task)
        missing = [k for k in tactile if f"videos/{k}/from_timestamp" not in row]
        if missing:
            plan.failures.append(
                EpisodeFailure.of(
                    str(path),
                    episode.episode_id,
                    DatasetError(f"episode metadata lacks the video features {', '.join(missing)}"),
                )
            )
            continue
        plan.jobs.append(EpisodeJob(source=str(path), reader=episode, task=task, rig=phase_rig))


def _named_gripper(info: dict[str, Any], rig: DatasetRigOptions, path: Path) -> GripperSpec:
    """The gripper named on the command line: ``FEATURE`` or ``FEATURE:NAME`` (or column number)."""
    assert rig.gripper is not None
    key, _, column = rig.gripper.partition(":")
    feat = info["features"].get(key)
    if feat is None or feat.get("dtype") in ("video", "image", "string"):
        have = ", ".join(k for k, f in info["features"].items() if f.get("dtype") not in ("video", "image"))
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


def _dataset_gripper(info: dict[str, Any], schema: RigSchema | None, path: Path) -> GripperSpec:
    """Where the gripper width is stored in the dataset, from the schema's feature columns."""
    if schema is not None and schema.gripper_spec is not None:
        g = schema.gripper
        for feature in schema.numeric_features:
            for col in feature.columns:
                if col.stream == g.stream and col.column == g.column and feature.key in info["features"]:
                    if col.offset != 0.0:
                        raise DatasetError(
                            f"gripper column {feature.key}.{col.name} has an offset; phases needs "
                            "width = stored / scale",
                            file=path / TACDATA_FILE,
                        )
                    return GripperSpec(
                        stream=feature.key,
                        key=feature.key,
                        column=col.name,
                        unit=g.unit,
                        scale_to_m=g.scale_to_m / col.scale,
                    )
    state = info["features"].get("observation.state", {})
    names = state.get("names")
    if isinstance(names, list) and "gripper" in names:
        return GripperSpec(
            stream="observation.state", key="observation.state", column="gripper", unit="m", scale_to_m=1.0
        )
    raise DatasetError(
        "cannot find the gripper width in the dataset: no tacdata schema in meta/tacdata.json maps "
        "it to a feature and observation.state has no `gripper` name; pass --schema",
        file=path / INFO_FILE,
    )


def _episode_rows(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    files = sorted((path / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not files:
        raise DatasetError(
            "no episode metadata (meta/episodes/*/*.parquet); was the dataset finalised?", file=path
        )
    rows: list[dict[str, Any]] = []
    for f in files:
        table = pq.read_table(f)
        keep = [c for c in table.column_names if not c.startswith("stats/")]
        rows.extend(table.select(keep).to_pylist())
    return sorted(rows, key=lambda r: int(r["episode_index"]))


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read {path.name} ({exc})", file=path) from exc
    if not isinstance(data, dict):
        raise DatasetError(f"{path.name} must hold a JSON object", file=path)
    return data


def _as_matrix(values: list[Any]) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    return arr.reshape(len(values), -1)


def _names(feature: dict[str, Any], width: int) -> list[str]:
    names = feature.get("names")
    if isinstance(names, dict):
        names = next(iter(names.values()), None)
    if isinstance(names, list) and len(names) == width and all(isinstance(n, str) for n in names):
        return names
    return [str(j) for j in range(width)]
