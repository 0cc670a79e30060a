"""``--write-back``: add per-frame ``c_t``, kept mask and phase labels to dataset sources.

Uses LeRobot's own dataset tools (``modify_features``), which write a new copy of the dataset
beside it, under the dataset's lock (:mod:`tacdata.lock`, the one ``ingest`` takes); the copy
is swapped in atomically by :class:`~tacdata.ingest.txn.Transaction` once it is complete, so
an interruption leaves the original untouched and a concurrent ingest waits its turn. The
dataset stays appendable: appended episodes get these columns at
:data:`tacdata.ingest.appendable.APPEND_DEFAULTS`.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tacdata.dataset import TacdataDataset
from tacdata.dataset.format import (
    C_T_FEATURE,
    FEATURE_ENTRY,
    FORMAT_VERSION,
    KEPT_FEATURE,
    PHASE_FEATURE,
    PHASE_FEATURES,
)
from tacdata.errors import DatasetError
from tacdata.faults import fault_point
from tacdata.ingest.txn import Transaction, sidecar
from tacdata.lock import dataset_lock
from tacdata.phases.contrasts import EpisodeContrast
from tacdata.phases.dataset import DatasetEpisode
from tacdata.phases.jobs import Plan
from tacdata.phases.options import PhaseOptions
from tacdata.phases.segment import Phase
from tacdata.phases.tables import read_episode_frames

__all__ = ["C_T_FEATURE", "KEPT_FEATURE", "PHASE_FEATURE", "write_back_datasets"]

FEATURES = PHASE_FEATURES


def write_back_datasets(
    plan: Plan, frames_path: Path, contrasts: Sequence[EpisodeContrast], *, options: PhaseOptions
) -> list[Path]:
    """Write the per-frame results into every dataset source of the run; returns those updated."""
    analysed: dict[tuple[str, str], int] = {(c.source, c.episode): i for i, c in enumerate(contrasts)}
    by_source: dict[str, dict[int, int]] = {}
    for job in plan.jobs:
        if isinstance(job.reader, DatasetEpisode):
            row = analysed.get((job.source, job.episode))
            episodes = by_source.setdefault(job.source, {})
            if row is not None:
                episodes[job.reader.index] = row
    updated = []
    for source, episodes in by_source.items():
        write_back(Path(source), frames_path, episodes, options=options)
        updated.append(Path(source))
    return updated


def write_back(root: Path, frames_path: Path, episodes: dict[int, int], *, options: PhaseOptions) -> None:
    """Add (or replace) the phase features of one dataset.

    Args:
        root: Dataset root.
        frames_path: ``frames.parquet`` of the run.
        episodes: Dataset episode index to the run's ``episode_index`` in ``frames.parquet``.
        options: Options of the run (recorded in the phase feature's ``info.json`` entry).
    """
    with dataset_lock(root) as locked:
        fault_point("writeback.locked")
        Transaction.recover(locked)
        _write_back_locked(locked, frames_path, episodes, options)


def _write_back_locked(
    root: Path, frames_path: Path, episodes: dict[int, int], options: PhaseOptions
) -> None:
    from tacdata.dataset.lerobot import load_dataset, modify_features

    c_t, kept, label = _per_row_values(root, frames_path, episodes)
    entries = _entries(options)
    dataset = load_dataset(root, repo_id=_repo_id(root), video_backend="pyav")
    present = [f for f in FEATURES if f in dataset.meta.features]
    txn = Transaction(root)
    stripped = sidecar(root, "phases-strip")
    for folder in (txn.work, stripped):
        shutil.rmtree(folder, ignore_errors=True)
    try:
        if present:  # LeRobot refuses to add a feature that exists: drop the old ones first
            dataset = modify_features(
                dataset, remove_features=present, output_dir=stripped, repo_id=dataset.repo_id
            )
        modify_features(
            dataset,
            add_features={
                C_T_FEATURE: (c_t, _feature("float32", entries[C_T_FEATURE])),
                KEPT_FEATURE: (kept, _feature("bool", entries[KEPT_FEATURE])),
                PHASE_FEATURE: (label, _feature("int64", entries[PHASE_FEATURE])),
            },
            output_dir=txn.work,
            repo_id=dataset.repo_id,
        )
        _add_stats(txn.work, {C_T_FEATURE: c_t, KEPT_FEATURE: kept, PHASE_FEATURE: label})
        _carry_extra_meta(root, txn.work)
    except (ValueError, KeyError, OSError) as exc:
        txn.abort()
        raise DatasetError(f"write-back failed ({exc}); the dataset is unchanged", file=root) from exc
    finally:
        shutil.rmtree(stripped, ignore_errors=True)
    fault_point("writeback.commit")
    txn.commit()


def _per_row_values(
    root: Path, frames_path: Path, episodes: dict[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values in the row order LeRobot's tools walk: sorted data files, rows as stored."""
    dataset = TacdataDataset.open(root)
    parts = [dataset.data_file_rows(f, ["episode_index", "frame_index"]) for f in dataset.data_paths()]
    ep = np.concatenate([p.column("episode_index").to_numpy() for p in parts]).astype(np.int64)
    frame = np.concatenate([p.column("frame_index").to_numpy() for p in parts]).astype(np.int64)
    c_t = np.zeros(len(ep), dtype=np.float32)
    kept = np.zeros(len(ep), dtype=bool)
    label = np.full(len(ep), int(Phase.NONE), dtype=np.int64)
    codes = {p.label: int(p) for p in Phase}
    for dataset_index, row in episodes.items():
        rows = read_episode_frames(frames_path, row).to_pydict()
        n = len(rows["frame"])
        at = np.flatnonzero((ep == dataset_index) & (frame < n))
        f = frame[at]
        values = np.asarray([0.0 if v is None else v for v in rows["c_t"]], dtype=np.float32)
        c_t[at] = values[f]
        kept[at] = np.asarray(rows["kept"], dtype=bool)[f]
        label[at] = np.asarray([codes[v] for v in rows["phase"]], dtype=np.int64)[f]
    return c_t, kept, label


def _add_stats(root: Path, values: dict[str, np.ndarray]) -> None:
    """Dataset statistics of the new features (LeRobot's own stats function and file format)."""
    from tacdata.dataset.lerobot import feature_stats, load_stats, write_stats

    stats = load_stats(root) or {}
    for key, array in values.items():
        stats[key] = feature_stats(array.astype(np.float64)[:, None], axis=0, keepdims=False)
    write_stats(stats, root)


def _entries(options: PhaseOptions) -> dict[str, dict[str, object]]:
    """What each written-back feature means, kept in its own ``info.json`` entry (LeRobot's tools copy it)."""
    meaning = {
        C_T_FEATURE: "tactile activity c_t (8-bit units), 0 where undefined (t < lag, not analysed)",
        KEPT_FEATURE: "frame enters the Q2 contrasts (t >= lag, no keyframe artifact)",
        PHASE_FEATURE: "phase code",
    }
    entries: dict[str, dict[str, object]] = {
        key: {"format": FORMAT_VERSION, "meaning": text} for key, text in meaning.items()
    }
    entries[PHASE_FEATURE] |= {"labels": {str(int(p)): p.label for p in Phase}, "options": options.as_dict()}
    return entries


def _feature(dtype: str, entry: dict[str, object]) -> dict[str, object]:
    return {"dtype": dtype, "shape": (1,), "names": None, FEATURE_ENTRY: entry}


def _carry_extra_meta(root: Path, tmp: Path) -> None:
    """Copy the files of ``meta/`` LeRobot's tool did not write (an older dataset's ``tacdata.json``)."""
    for item in (root / "meta").iterdir():
        target = tmp / "meta" / item.name
        if not target.exists():
            (shutil.copytree if item.is_dir() else shutil.copy2)(item, target)


def _repo_id(root: Path) -> str:
    return f"local/{root.name}"
