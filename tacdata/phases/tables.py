"""``frames.parquet`` (written episode by episode) and ``episodes.parquet``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tacdata.phases.contrasts import PHASE_LABELS, EpisodeContrast
from tacdata.phases.episode import EpisodeAnalysis

__all__ = ["FRAMES_SCHEMA", "FramesWriter", "episode_rows", "read_episode_frames", "write_episodes"]

FRAMES_FILE = "frames.parquet"
EPISODES_FILE = "episodes.parquet"

#: Columns of ``frames.parquet``: one row per analysed frame of every episode.
FRAMES_SCHEMA = pa.schema(
    [
        ("episode_index", pa.int32()),
        ("episode", pa.string()),
        ("frame", pa.int32()),
        ("c_t", pa.float64()),
        ("kept", pa.bool_()),
        ("phase", pa.string()),
        ("width_mm", pa.float64()),
    ]
)


class FramesWriter:
    """Append each episode's per-frame arrays to ``frames.parquet`` as it finishes.

    Rows are buffered up to ``row_group_rows`` and flushed as one row group, so memory stays
    bounded however many episodes run.
    """

    def __init__(self, path: Path, *, row_group_rows: int = 65_536) -> None:
        self.path = Path(path)
        self._tmp = self.path.with_name(self.path.name + ".tmp")
        self._writer = pq.ParquetWriter(self._tmp, FRAMES_SCHEMA)
        self._buffer: list[pa.Table] = []
        self._rows = 0
        self._limit = row_group_rows

    def write(self, episode_index: int, analysis: EpisodeAnalysis) -> None:
        """Append one episode."""
        n = analysis.frames
        c_t = pa.array(analysis.c_t, mask=np.isnan(analysis.c_t), type=pa.float64())
        table = pa.table(
            [
                pa.array(np.full(n, episode_index, dtype=np.int32)),
                pa.array([analysis.episode] * n, type=pa.string()),
                pa.array(np.arange(n, dtype=np.int32)),
                c_t,
                pa.array(analysis.kept),
                pa.array(analysis.phase_labels(), type=pa.string()),
                pa.array(analysis.width_mm, type=pa.float64()),
            ],
            schema=FRAMES_SCHEMA,
        )
        self._buffer.append(table)
        self._rows += n
        if self._rows >= self._limit:
            self._flush()

    def _flush(self) -> None:
        if self._buffer:
            self._writer.write_table(pa.concat_tables(self._buffer))
        self._buffer = []
        self._rows = 0

    def close(self) -> None:
        """Flush and move the finished file into place."""
        if self._writer is None:
            return
        self._flush()
        self._writer.close()
        self._writer = None
        self._tmp.replace(self.path)

    def __enter__(self) -> FramesWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        elif self._writer is not None:
            self._writer.close()
            self._tmp.unlink(missing_ok=True)


def episode_rows(contrasts: Sequence[EpisodeContrast]) -> pa.Table:
    """One row per episode: identity, counts, and every phase's frames, ratio and shares."""
    cols: dict[str, list[object]] = {
        "episode_index": list(range(len(contrasts))),
        "source": [c.source for c in contrasts],
        "episode": [c.episode for c in contrasts],
        "task": [c.task for c in contrasts],
        "frames": [c.frames for c in contrasts],
        "candidate_frames": [c.candidates for c in contrasts],
        "dropped_keyframe_frames": [c.dropped for c in contrasts],
        "kept_frames": [c.kept for c in contrasts],
        "holds": [c.holds for c in contrasts],
        "analysed": [c.analysed for c in contrasts],
        "mean_c": [c.mean_c for c in contrasts],
    }
    for label in PHASE_LABELS:
        pcs = [c.phases.get(label) for c in contrasts]
        cols[f"{label}_frames"] = [p.frames if p else None for p in pcs]
        cols[f"{label}_ratio"] = [p.ratio if p else None for p in pcs]
        cols[f"{label}_frame_share"] = [p.frame_share if p else None for p in pcs]
        cols[f"{label}_change_share"] = [p.change_share if p else None for p in pcs]
    types = {
        "episode_index": pa.int32(),
        "source": pa.string(),
        "episode": pa.string(),
        "task": pa.string(),
        "analysed": pa.bool_(),
        "mean_c": pa.float64(),
    }
    arrays = {}
    for name, values in cols.items():
        kind = types.get(name)
        if kind is None:
            kind = pa.float64() if name.endswith(("_ratio", "_share")) else pa.int32()
        arrays[name] = pa.array(values, type=kind)
    return pa.table(arrays)


def write_episodes(path: Path, contrasts: Sequence[EpisodeContrast]) -> None:
    """Write ``episodes.parquet``."""
    pq.write_table(episode_rows(contrasts), path)


def read_episode_frames(path: Path, episode_index: int) -> pa.Table:
    """The rows of one episode from ``frames.parquet``."""
    return pq.read_table(path, filters=[("episode_index", "==", episode_index)])
