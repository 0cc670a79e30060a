"""Log one episode of a LeRobot v3.0 dataset (as written by ``tacdata ingest``) to rerun.

Reads the dataset through its owner (:class:`~tacdata.dataset.TacdataDataset`: metadata,
layout, what each video feature shows, provenance) and the episode's rows of ``data/`` and its
segment of each shared video file: no decoded frames, no LeRobot dataset object. Works on any
v3.0 dataset; tacdata's own facts add the canvas layout, what each video feature shows and the
episode's provenance and alignment report.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import rerun as rr

from tacdata.canvas import CanvasLayout
from tacdata.dataset.features import VideoKind
from tacdata.dataset.reader import TacdataDataset
from tacdata.errors import TacdataError
from tacdata.schema import RigSchema
from tacdata.sources.base import EpisodeReader
from tacdata.view.document import log_documents, markdown_table
from tacdata.view.episode import CANVAS, PLOTS, TACTILE, VISUAL, EpisodeLog
from tacdata.view.plots import dataset_plots
from tacdata.view.series import log_plots
from tacdata.view.timeline import SampleTimes
from tacdata.view.video import VideoMethod, log_video

__all__ = ["DatasetSource"]

_BOOKKEEPING = frozenset({"timestamp", "frame_index", "episode_index", "index", "task_index"})


class DatasetSource:
    """A LeRobot v3.0 dataset on disk, read episode by episode for the viewer.

    Args:
        root: Dataset folder (holds ``meta/info.json``).
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.dataset = TacdataDataset.open(self.root)  # v2.x: LeRobot's conversion command
        self.info: dict[str, Any] = self.dataset.info
        self.fps = float(self.info.get("fps") or 30)
        self.features: dict[str, dict[str, Any]] = self.info.get("features", {})

    @property
    def layout(self) -> CanvasLayout | None:
        """The canvas layout, when the dataset has one."""
        return self.dataset.layout

    @property
    def schema(self) -> RigSchema | None:
        """The rig schema the dataset was ingested with (``None`` for other datasets)."""
        return self.dataset.schema

    def check_index(self, index: int) -> None:
        """Raise unless ``index`` is an episode of the dataset (the owner's message names the range)."""
        self.dataset.episode(index)

    def episode_id(self, index: int) -> str:
        """``episode_NNNNNN`` (the raw source id is in the metadata document)."""
        return f"episode_{index:06d}"

    def _tacdata_episode(self, index: int) -> dict[str, Any]:
        """The episode's provenance as a plain record (empty when not kept)."""
        prov = self.dataset.provenance(self.dataset.episode(index))
        return prov.to_dict() if prov is not None else {}

    def frames(self, index: int) -> pl.DataFrame:
        """The episode's rows of ``data/`` (numeric features), in frame order."""
        return pl.DataFrame(self.dataset.rows(self.dataset.episode(index)))

    def numeric_columns(self, data: pl.DataFrame) -> dict[str, dict[str, np.ndarray]]:
        """Each numeric feature as ``{value name: (N,) array}`` (names from ``info.json``)."""
        out: dict[str, dict[str, np.ndarray]] = {}
        for key, ft in self.features.items():
            if (
                key in _BOOKKEEPING
                or ft.get("dtype") in ("video", "image", "string")
                or key not in data.columns
            ):
                continue
            values = _matrix(data[key])
            names = ft.get("names")
            if isinstance(names, dict):  # LeRobot also allows {"motors": [...]}
                names = next(iter(names.values()), None)
            if not isinstance(names, list) or len(names) != values.shape[1]:
                names = [str(i) for i in range(values.shape[1])]
            out[key] = {str(n): values[:, i] for i, n in enumerate(names)}
        return out

    def video_keys(self) -> list[str]:
        """Video features, canvas first."""
        keys = [k for k, ft in self.features.items() if ft.get("dtype") == "video"]
        canvas = self.dataset.canvas_key
        return sorted(keys, key=lambda k: k != canvas)

    def video_entity(self, key: str) -> str:
        """Entity path of a video feature: ``canvas``, ``visual/<view>`` or ``tactile/<view>``."""
        video = self.dataset.videos[key]  # described by tacdata, or guessed from the key
        if video.kind is VideoKind.CANVAS:
            return CANVAS
        return f"{TACTILE if video.kind is VideoKind.TACTILE else VISUAL}/{video.source}"

    def log_episode(
        self,
        rec: rr.RecordingStream,
        index: int,
        *,
        prefer: VideoMethod | None = None,
        phases: bool = True,
        hevc_to_av1: bool = False,
    ) -> EpisodeLog:
        """Log one episode's videos, numeric features, documents and (optionally) phases.

        ``hevc_to_av1`` re-encodes HEVC videos (copied tactile streams) to AV1.
        """
        episode = self.dataset.episode(index)
        data = self.frames(index)
        n = data.height
        clock = SampleTimes(
            data["frame_index"].to_numpy().astype(np.int64), SampleTimes.regular(n, self.fps).time_ns
        )
        log = EpisodeLog(episode=self.episode_id(index), frames=n, fps=self.fps, instruction=episode.task)
        log.clock = clock
        sources = {k: (cols, clock) for k, cols in self.numeric_columns(data).items()}
        specs = dataset_plots(self.schema) if self.schema is not None else []
        log.series += log_plots(rec, sources, specs, other_root=f"{PLOTS}/other", extents=log.extents)
        for key in self.video_keys():
            where = self.dataset.segment(episode, key)
            if not where.path.is_file():  # the numbers are still worth seeing
                log.notes.append(f"{key}: video file {where.path} is missing; not shown")
                continue
            video = log_video(
                rec,
                self.video_entity(key),
                where.path,
                clock,
                segment=where,
                prefer=prefer,
                hevc_to_av1=hevc_to_av1,
                episode=log.episode,
                stream=key,
            )
            log.videos.append(video)
        if phases:
            self._log_phases(rec, index, log)
        self._log_metadata(rec, index, log)
        return log

    def _log_phases(self, rec: rr.RecordingStream, index: int, log: EpisodeLog) -> None:
        """Phases come from the raw episode the dataset was ingested from, when it is still there.

        The dataset's own tactile video is re-encoded (or a GOP-2 canvas) and would turn the
        keyframe-artifact rule into noise; the raw HEVC streams carry the real keyframes.
        """
        reader = self._raw_episode(index, log)
        if reader is None:
            return
        from tacdata.view.phases import log_phases

        log_phases(rec, reader, log, schema=self.schema)

    def _raw_episode(self, index: int, log: EpisodeLog) -> EpisodeReader | None:
        """The recorded raw episode itself, never a walk of a recorded folder.

        Provenance is data: a hostile or stale ``source_root`` (``/``) must not make ``view``
        scan a filesystem. ``source_root`` is the episode's folder or recording file as
        ingested; only an episode folder itself, or that one file, is opened.
        """
        from tacdata.sources import open_episodes
        from tacdata.sources.folder.reader import FolderEpisode, is_episode_folder

        ep = self._tacdata_episode(index)
        root, source_id = ep.get("source_root"), str(ep.get("source_id") or "")
        missing = "phases: the raw source of this episode is not available, c_t and phases not logged"
        path = Path(root) if isinstance(root, str) and root else None
        try:
            if path is not None and path.is_dir() and is_episode_folder(path):
                return FolderEpisode(path, root=path.parent)
            if path is not None and path.is_file():  # one recording: opening it reads only that file
                readers = list(open_episodes(path, schema=self.schema))
                same = [r for r in readers if source_id.endswith(r.episode_id)]
                return (same or readers)[0]
        except (TacdataError, IndexError, OSError) as exc:
            log.notes.append(f"phases: cannot open the raw source {root} ({exc})")
            return None
        log.notes.append(missing)
        return None

    def _log_metadata(self, rec: rr.RecordingStream, index: int, log: EpisodeLog) -> None:
        ep = self._tacdata_episode(index)
        described = {k: v.describe() for k, v in self.dataset.videos.items()}
        by_entity = {v.entity: v for v in log.videos}
        rows = []
        for key in self.video_keys():
            v = by_entity.get(self.video_entity(key))
            mode = described.get(key, {}).get("mode", "-")
            if v is None:
                rows.append([self.video_entity(key), "-", "missing", 0, mode])
            else:
                rows.append([v.entity, v.codec, v.method.value, v.frames_in_file, mode])
        sections = {
            "episode": f"- dataset: `{self.root}`\n- episode_index: {index}\n- frames: {log.frames} at "
            f"{log.fps:g} Hz\n- source: `{ep.get('source_id', '?')}` in `{ep.get('source_root', '?')}`",
            "videos": markdown_table(["entity", "codec", "logged as", "frames", "ingest mode"], rows),
        }
        if ep.get("alignment"):
            sections["alignment report"] = "```json\n" + json.dumps(ep["alignment"], indent=1) + "\n```"
        if ep.get("warnings"):
            sections["ingest warnings"] = "\n".join(f"- {w}" for w in ep["warnings"])
        if ep.get("files"):
            sections["source files"] = "\n".join(f"- `{f.get('path', f)}`" for f in ep["files"])
        if log.notes:
            sections["notes"] = "\n".join(f"- {n}" for n in log.notes)
        log_documents(
            rec, title=f"{self.root.name} {log.episode}", instruction=log.instruction, sections=sections
        )


def _matrix(column: pl.Series) -> np.ndarray:
    """``(N, K)`` float64 values of a scalar, fixed-size array or list column.

    Variable-length ``list<float>`` columns (datasets not written by tacdata) are padded with
    NaN to their longest row, which plots as a gap.
    """
    if isinstance(column.dtype, pl.Array):
        column = column.cast(pl.List(column.dtype.inner))
    if not isinstance(column.dtype, pl.List):
        return np.asarray(column.cast(pl.Float64).to_numpy(), dtype=np.float64).reshape(len(column), -1)
    lengths = column.list.len().fill_null(0).to_numpy()
    width = int(lengths.max()) if len(lengths) else 0
    flat = column.explode().cast(pl.Float64).to_numpy()
    if np.all(lengths == width):
        return np.asarray(flat, dtype=np.float64).reshape(len(column), width)
    out = np.full((len(column), width), np.nan)
    rows = column.cast(pl.List(pl.Float64)).to_list()
    for i, row in enumerate(rows):
        if row:
            out[i, : len(row)] = np.asarray(row, dtype=np.float64)
    return out
