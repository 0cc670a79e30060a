"""Per-episode provenance that LeRobot's edits drop: what was lost, and rebuilding it.

LeRobot 0.4.4's ``delete_episodes`` and ``split`` (and so a ``merge`` of their results) write
``meta/episodes`` from their own columns only, dropping tacdata's provenance columns
(:data:`~tacdata.dataset.format.PROVENANCE_COLUMN`, ...). What the edited dataset still holds
cannot say where an episode came from: only its task text survives (in LeRobot's task list).
The dataset it was edited from still has it, and every kept episode's rows are copied
unchanged (the bookkeeping columns renumbered), so :func:`restore_provenance` finds each
episode's source by its rows and writes the source's provenance columns back.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tacdata.dataset.format import (
    EPISODES_DIR,
    PHASE_FEATURES,
    PROVENANCE_COLUMN,
    SOURCE_HASH_COLUMN,
    SOURCE_ID_COLUMN,
)
from tacdata.dataset.provenance import EpisodeProvenance
from tacdata.dataset.reader import TacdataDataset
from tacdata.errors import DatasetError
from tacdata.lock import dataset_lock

__all__ = ["RestoreResult", "restore_provenance"]

_COLUMNS = (SOURCE_ID_COLUMN, SOURCE_HASH_COLUMN, PROVENANCE_COLUMN)


@dataclass(frozen=True)
class RestoreResult:
    """What :func:`restore_provenance` did.

    Attributes:
        restored: Episode index -> ``(source dataset, its episode index)`` the provenance came from.
        unmatched: Episodes that lacked provenance and match no source episode with it.
        ambiguous: Episodes whose rows match source episodes of different provenance.
    """

    restored: dict[int, tuple[Path, int]]
    unmatched: tuple[int, ...]
    ambiguous: tuple[int, ...]


def restore_provenance(root: Path, sources: Sequence[Path]) -> RestoreResult:
    """Write back the provenance of each episode of ``root`` that lost it, from ``sources``.

    An episode's source is the episode of a source dataset with the same task, length and
    rows (every numeric feature both datasets have, and timestamps; not the phase
    write-back's columns). Each ``meta/episodes`` file is rewritten atomically, under the
    dataset's lock; episodes that already have provenance are left as they are.

    Raises:
        DatasetError: ``root`` or a source is not a tacdata dataset, or a source has no
            provenance to give.
    """
    with dataset_lock(Path(root)) as locked:  # ingest and write-back rewrite meta/episodes too
        return _restore(locked, sources)


def _restore(root: Path, sources: Sequence[Path]) -> RestoreResult:
    dataset = TacdataDataset.open(root)
    if not dataset.is_tacdata:
        raise DatasetError("not a tacdata dataset: nothing to restore provenance into", file=dataset.root)
    missing = dataset.missing_provenance()
    if not missing:
        return RestoreResult(restored={}, unmatched=(), ambiguous=())
    matches: dict[int, list[tuple[Path, int, EpisodeProvenance]]] = {i: [] for i in missing}
    own: dict[tuple[str, ...], dict[int, str]] = {}
    for source_root in sources:
        source = TacdataDataset.open(Path(source_root))
        keys = _common_keys(dataset, source)
        if keys not in own:
            own[keys] = _fingerprints(dataset, keys, only=set(missing))
        prints = _fingerprints(source, keys)
        by_print: dict[str, list[tuple[Path, int, EpisodeProvenance]]] = {}
        for ep in source.episodes:
            prov = source.provenance(ep)
            if prov is not None:
                by_print.setdefault(prints[ep.index], []).append((source.root, ep.index, prov))
        if not by_print:
            raise DatasetError("the source dataset has no per-episode provenance to give", file=source.root)
        for index in missing:
            matches[index] += by_print.get(own[keys].get(index, ""), [])
    restored: dict[int, tuple[Path, int]] = {}
    provenance: dict[int, EpisodeProvenance] = {}
    unmatched: list[int] = []
    ambiguous: list[int] = []
    for index, found in matches.items():
        if not found:
            unmatched.append(index)
        elif len({repr(p.to_dict()) for _, _, p in found}) > 1:
            ambiguous.append(index)
        else:
            restored[index] = (found[0][0], found[0][1])
            provenance[index] = found[0][2]
    if provenance:
        _write_columns(dataset, provenance)
    return RestoreResult(restored=restored, unmatched=tuple(unmatched), ambiguous=tuple(ambiguous))


def _common_keys(a: TacdataDataset, b: TacdataDataset) -> tuple[str, ...]:
    keys = (set(a.numeric_keys()) & set(b.numeric_keys())) - set(PHASE_FEATURES)
    return ("timestamp", *sorted(keys))


def _fingerprints(
    dataset: TacdataDataset, keys: tuple[str, ...], only: set[int] | None = None
) -> dict[int, str]:
    """Episode index -> SHA-256 of its task, length and rows of ``keys`` (in frame order)."""
    tasks = {ep.index: ep.task for ep in dataset.episodes}
    out: dict[int, str] = {}
    for path in dataset.data_paths():
        table = pq.read_table(path, columns=["episode_index", "frame_index", *keys]).to_pandas()
        for index, rows in table.groupby("episode_index"):
            index = int(index)
            if only is not None and index not in only:
                continue
            rows = rows.sort_values("frame_index")
            digest = hashlib.sha256(f"{tasks.get(index, '')}\0{len(rows)}\n".encode())
            for key in keys:
                values = np.asarray([np.asarray(v, dtype=np.float64) for v in rows[key]])
                digest.update(key.encode() + b"\0" + values.tobytes())
            out[index] = digest.hexdigest()
    return out


def _write_columns(dataset: TacdataDataset, provenance: dict[int, EpisodeProvenance]) -> None:
    """Fill tacdata's provenance columns of ``meta/episodes`` (every file gets them: one schema)."""
    for path in sorted((dataset.root / EPISODES_DIR).glob("*/*.parquet")):
        table = pq.read_table(path)
        indices = [int(i) for i in table.column("episode_index").to_pylist()]
        for name in _COLUMNS:
            have = table.column(name).to_pylist() if name in table.column_names else [None] * len(indices)
            values = [
                provenance[i].columns()[name] if i in provenance and not have[k] else have[k]
                for k, i in enumerate(indices)
            ]
            column = pa.array(values, type=pa.string())
            if name in table.column_names:
                table = table.set_column(table.column_names.index(name), name, column)
            else:
                table = table.append_column(name, column)
        tmp = path.with_name(path.name + ".tmp")
        pq.write_table(table, tmp)
        tmp.replace(path)
