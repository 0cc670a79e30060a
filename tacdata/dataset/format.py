"""The on-disk format of a tacdata dataset: every file name, key and column tacdata adds.

A tacdata dataset is a LeRobot v3.0 dataset. What tacdata adds must survive LeRobot's own
tools (``lerobot-edit-dataset``, ``aggregate_datasets``), which rebuild ``meta/info.json``'s
top level, copy its ``features`` entries verbatim and drop unknown files. So:

- dataset-level facts sit in features' own entries of ``info.json``, under
  :data:`FEATURE_ENTRY`: each video feature says what it shows and how it was encoded, the
  canvas feature holds the layout, and one anchor feature (:func:`anchor_key`) the rig schema.
  LeRobot's aggregation requires equal ``features``, so nothing per run or per episode goes
  there;
- per-episode provenance sits in columns of ``meta/episodes`` (:data:`PROVENANCE_COLUMN`, ...),
  which ``remove_feature`` and ``aggregate_datasets`` copy and ``delete_episodes`` / ``split``
  drop (:meth:`~tacdata.dataset.reader.TacdataDataset.provenance_loss` then says what was lost and
  :func:`~tacdata.dataset.restore.restore_provenance` writes it back from the original).

Datasets written by tacdata before this format kept all of it in ``meta/tacdata.json``
(:data:`LEGACY_META_FILE`); they are still read.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "BOOKKEEPING_FEATURES",
    "C_T_FEATURE",
    "DEFAULT_CANVAS_KEY",
    "EPISODES_DIR",
    "FEATURE_ENTRY",
    "FORMAT_VERSION",
    "INFO_FILE",
    "KEPT_FEATURE",
    "LEGACY_META_FILE",
    "PHASE_FEATURE",
    "PHASE_FEATURES",
    "PROVENANCE_COLUMN",
    "SOURCE_HASH_COLUMN",
    "SOURCE_ID_COLUMN",
    "STATS_FILE",
    "TASKS_FILE",
    "V30",
    "anchor_key",
    "convert_command",
    "is_dataset",
]

#: LeRobot's format version that tacdata reads and writes (lerobot 0.4.4).
V30 = "v3.0"
INFO_FILE = "meta/info.json"
STATS_FILE = "meta/stats.json"
TASKS_FILE = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
#: tacdata's own metadata file of datasets written before the format moved into info.json.
LEGACY_META_FILE = "meta/tacdata.json"

#: Key of tacdata's entry inside a feature's ``info.json`` entry.
FEATURE_ENTRY = "tacdata"
#: Version of what tacdata stores (bumped when the entries change meaning).
FORMAT_VERSION = 1

#: ``meta/episodes`` column: the raw episode's id (path relative to its source root).
SOURCE_ID_COLUMN = "tacdata/source_id"
#: ``meta/episodes`` column: SHA-256 over the episode's source files (resume skips it).
SOURCE_HASH_COLUMN = "tacdata/source_hash"
#: ``meta/episodes`` column: the rest of the provenance as JSON (files, alignment report, ...).
PROVENANCE_COLUMN = "tacdata/provenance"

#: Columns LeRobot writes itself in every data file.
BOOKKEEPING_FEATURES = frozenset({"timestamp", "frame_index", "episode_index", "index", "task_index"})
#: The canvas feature when a schema names none.
DEFAULT_CANVAS_KEY = "observation.images.canvas"

#: Per-frame tactile activity written back by ``tacdata phases --write-back``.
C_T_FEATURE = "phases.c_t"
#: Whether the frame enters the Q2 contrasts (``t >= lag``, no keyframe artifact).
KEPT_FEATURE = "phases.kept"
#: :class:`~tacdata.phases.Phase` code of the frame (-1: none / not analysed).
PHASE_FEATURE = "phases.label"
PHASE_FEATURES = (C_T_FEATURE, KEPT_FEATURE, PHASE_FEATURE)


def anchor_key(features: Mapping[str, Mapping[str, Any]]) -> str | None:
    """The feature whose entry holds the dataset-level facts (the rig schema).

    The canvas (the video feature whose entry says ``kind: canvas``), else the first video
    feature, else the first other feature; ``None`` when there are only bookkeeping columns.
    """
    own = [k for k in features if k not in BOOKKEEPING_FEATURES]
    for key in own:
        entry = features[key].get(FEATURE_ENTRY)
        if isinstance(entry, Mapping) and entry.get("kind") == "canvas":
            return key
    videos = [k for k in own if features[k].get("dtype") == "video"]
    candidates = videos or own
    return candidates[0] if candidates else None


def is_dataset(path: Path) -> bool:
    """Whether ``path`` is a LeRobot dataset root (it holds ``meta/info.json``)."""
    return (Path(path) / INFO_FILE).is_file()


def convert_command(root: Path) -> str:
    """LeRobot's own command that converts the v2.1 dataset at ``root`` to v3.0 in place.

    The converter takes the dataset at ``--root/--repo-id`` and keeps the original beside it
    as ``<name>_old``.
    """
    root = Path(root).resolve()
    return (
        "python -m lerobot.datasets.v30.convert_dataset_v21_to_v30 "
        f"--repo-id={root.name} --root={root.parent} --push-to-hub=false"
    )
