"""Append staged episodes to a LeRobot v3.0 dataset with lerobot 0.4.4's own writer code.

The episode rows go through ``LeRobotDataset._save_episode_data``, the pre-encoded videos
through ``_save_episode_video`` (concatenated into LeRobot's chunked files) and the episode
metadata and stats through ``LeRobotDatasetMetadata.save_episode``: the files are what
LeRobot itself writes. Only the PNG round trip and LeRobot's own encoding are skipped.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import tacdata
from tacdata.canvas import META_FILE
from tacdata.errors import DatasetError
from tacdata.ingest.episode import StagedEpisode
from tacdata.ingest.ffmpeg_log import ffmpeg_quiet
from tacdata.ingest.options import VideoFeature
from tacdata.ingest.stats import reduce_video_stats
from tacdata.schema import RigSchema

__all__ = ["DatasetWriter", "lerobot_features", "read_tacdata_meta"]


def lerobot_features(
    schema: RigSchema, videos: list[VideoFeature], shapes: dict[str, tuple[int, int]]
) -> dict[str, dict[str, Any]]:
    """LeRobot's ``features`` dict for a schema and the video shapes ``(h, w)`` per feature."""
    features: dict[str, dict[str, Any]] = {}
    for key, spec in schema.features.items():
        base = schema.features[spec.shift.of] if spec.shift is not None else spec
        features[key] = {"dtype": spec.dtype, "shape": (len(base.columns),), "names": base.names}
    for v in videos:
        h, w = shapes[v.key]
        features[v.key] = {"dtype": "video", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
    return features


def read_tacdata_meta(root: Path) -> dict[str, Any] | None:
    """``meta/tacdata.json`` of a dataset, or ``None`` when it has none."""
    path = Path(root) / META_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{META_FILE} is not valid JSON ({exc})", file=path) from exc
    if not isinstance(data, dict):
        raise DatasetError(f"{META_FILE} must hold a JSON object", file=path)
    return data


class DatasetWriter:
    """Open (or create) the dataset at ``root`` and append staged episodes to it.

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
        self._ds: Any = None
        self.meta: dict[str, Any] = read_tacdata_meta(self.root) or self._new_meta()
        if self.root.exists():
            self._ds = self._open()

    def _new_meta(self) -> dict[str, Any]:
        return {
            "tacdata_version": tacdata.__version__,
            "canvas": self.schema.canvas_layout.to_dict() if self.schema.has_canvas else None,
            "canvas_key": self.schema.canvas_feature if self.schema.has_canvas else None,
            "video_features": {v.key: v.describe() for v in self.videos},
            "schema": self.schema.to_dict(),
            "episodes": [],
        }

    def _open(self) -> Any:
        """A LeRobot writer resumed on the dataset's metadata, without loading its frames.

        ``LeRobotDataset(...)`` would convert every data file into an Arrow cache on each
        commit; appending needs only the metadata, so the writer is set up as
        ``LeRobotDataset.create`` sets it up, on the loaded ``LeRobotDatasetMetadata``.
        """
        _quiet()
        from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

        try:
            meta = LeRobotDatasetMetadata(self.repo_id, root=self.root)
            ds = LeRobotDataset.__new__(LeRobotDataset)
            ds.meta, ds.repo_id, ds.root, ds.revision = meta, meta.repo_id, meta.root, None
            ds.tolerance_s, ds.image_writer, ds.batch_encoding_size = 1e-4, None, 1
            ds.episodes_since_last_encoding, ds.vcodec, ds._encoder_threads = 0, "libsvtav1", None
            ds.episode_buffer, ds.episodes, ds.hf_dataset = None, None, None
            ds.image_transforms, ds.delta_timestamps, ds.delta_indices = None, None, None
            ds._absolute_to_relative_idx, ds.video_backend = None, "pyav"
            ds.writer, ds.latest_episode, ds._current_file_start_frame = None, None, None
            ds._lazy_loading, ds._recorded_frames = False, meta.total_frames
            ds._writer_closed_for_reading, ds._streaming_encoder = False, None
            return ds
        except Exception as exc:  # LeRobot raises many unrelated types on a broken dataset
            raise DatasetError(
                f"cannot open the existing dataset to append ({type(exc).__name__}: {exc}); "
                "run `tacdata check` on it, or pass --overwrite to replace it",
                file=self.root,
            ) from exc

    def _create(self, staged: StagedEpisode) -> Any:
        _quiet()
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        shapes = {k: (v.height, v.width) for k, v in staged.videos.items()}
        return LeRobotDataset.create(
            self.repo_id,
            fps=self.schema.fps,
            features=lerobot_features(self.schema, self.videos, shapes),
            root=self.root,
            robot_type=self.schema.robot_type,
            use_videos=True,
            video_backend="pyav",
        )

    @property
    def ingested_hashes(self) -> set[str]:
        """Source hashes of every episode in the dataset."""
        return {e["source_hash"] for e in self.meta.get("episodes", [])}

    def check_compatible(self, staged: StagedEpisode) -> None:
        """Raise when ``staged`` does not fit the dataset's features (shape, keys)."""
        if self._ds is None:
            return
        have = self._ds.meta.features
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
        extra = sorted(
            set(have) - set(want) - {"timestamp", "frame_index", "episode_index", "index", "task_index"}
        )
        if extra:
            raise DatasetError(
                f"the dataset has features this run does not write ({', '.join(extra)}); append with the "
                "same schema and options, or use --overwrite",
                file=self.root,
            )

    def append(self, staged: StagedEpisode) -> int:
        """Append one staged episode; returns its episode index."""
        from lerobot.datasets.compute_stats import compute_episode_stats

        if self._ds is None:
            self._ds = self._create(staged)
        self.check_compatible(staged)
        ds = self._ds
        n = staged.length
        ep = ds.meta.total_episodes
        ds.meta.save_episode_tasks([staged.task])
        buffer: dict[str, Any] = {
            "timestamp": (np.arange(n) / ds.fps).astype(np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, ep, dtype=np.int64),
            "index": np.arange(ds.meta.total_frames, ds.meta.total_frames + n, dtype=np.int64),
            "task_index": np.full(n, ds.meta.get_task_index(staged.task), dtype=np.int64),
        }
        buffer.update(staged.features)
        numeric = {k: v for k, v in ds.features.items() if v["dtype"] not in ("video", "image")}
        stats = compute_episode_stats({k: buffer[k] for k in numeric}, numeric)
        for key, video in staged.videos.items():
            stats[key] = reduce_video_stats(np.load(video.samples))
        with _images_embedded_only_if_any(ds):
            metadata = ds._save_episode_data(buffer)
        for key in ds.meta.video_keys:
            metadata.update(self._save_video(key, ep, staged.videos[key].path))
        ds.meta.save_episode(ep, n, [staged.task], stats, metadata)
        self.meta["episodes"].append(
            {
                "episode_index": ep,
                "source_id": staged.source_id,
                "source_root": staged.source_root,
                "source_hash": staged.source_hash,
                "length": n,
                "task": staged.task,
                "files": staged.files,
                "alignment": staged.alignment,
                "video_modes": {k: v.mode for k, v in staged.videos.items()},
                "warnings": staged.warnings,
            }
        )
        return ep

    def _save_video(self, key: str, ep: int, staged_path: Path) -> dict[str, Any]:
        """Hand a staged video to LeRobot, starting a new file when codec headers differ."""
        ds = self._ds
        tmp = Path(tempfile.mkdtemp(dir=self.root)) / staged_path.name
        shutil.copyfile(staged_path, tmp)
        limit = ds.meta.info["video_files_size_in_mb"]
        latest = ds.meta.latest_episode
        if latest is not None and f"videos/{key}/chunk_index" in latest:
            current = self.root / ds.meta.video_path.format(
                video_key=key,
                chunk_index=latest[f"videos/{key}/chunk_index"][0],
                file_index=latest[f"videos/{key}/file_index"][0],
            )
            if current.is_file() and _extradata(current) != _extradata(tmp):
                ds.meta.info["video_files_size_in_mb"] = 0  # forces LeRobot to open a new file
        _quiet()
        try:
            return ds._save_episode_video(key, ep, temp_path=tmp)
        finally:
            ds.meta.info["video_files_size_in_mb"] = limit

    def finalize(self) -> None:
        """Close LeRobot's writers (parquet footers) and write ``meta/tacdata.json``."""
        if self._ds is None:
            return
        self._ds.finalize()
        path = self.root / META_FILE
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.meta, indent=1))
        tmp.replace(path)

    @property
    def episodes(self) -> int:
        """Episodes in the dataset so far."""
        return 0 if self._ds is None else int(self._ds.meta.total_episodes)


@contextlib.contextmanager
def _images_embedded_only_if_any(ds: Any) -> Iterator[None]:
    """Skip LeRobot's ``embed_images`` while saving rows of a dataset that has no image feature.

    ``_save_episode_data`` always runs ``embed_images``: a row-by-row ``datasets.map`` of
    ``embed_table_storage`` that costs about 0.7 s per episode, and that returns its input
    unchanged when no column holds images (``require_storage_embed`` is false for every
    column; videos are not columns). Everything else of LeRobot's writer runs as it is.
    """
    from datasets.features.features import require_storage_embed
    from lerobot.datasets import lerobot_dataset

    if any(require_storage_embed(f) for f in ds.hf_features.values()):
        yield
        return
    original = lerobot_dataset.embed_images
    lerobot_dataset.embed_images = lambda dataset: dataset
    try:
        yield
    finally:
        lerobot_dataset.embed_images = original


def _quiet() -> None:
    """Silence per-episode progress bars of datasets and the muxer chatter of FFmpeg.

    Never through ``av.logging.set_level``: that installs PyAV's Python log callback, which
    needs the GIL in FFmpeg's decoder threads and deadlocks when a threaded decoder is freed.
    FFmpeg's own level is set on its C default callback instead.
    """
    import datasets

    datasets.disable_progress_bars()
    ffmpeg_quiet()


def _extradata(path: Path) -> bytes | None:
    import av

    with av.open(str(path)) as c:
        ctx = c.streams.video[0].codec_context
        header = f"{ctx.name}:{ctx.width}x{ctx.height}:{ctx.pix_fmt}:".encode()
        return header + bytes(ctx.extradata or b"")
