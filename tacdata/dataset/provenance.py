"""Where each episode of a tacdata dataset came from: its row of ``meta/episodes`` columns.

Written through LeRobot's own ``save_episode`` as extra episode-metadata columns
(:data:`~tacdata.dataset.format.SOURCE_ID_COLUMN`, ...): LeRobot's ``remove_feature`` and
``aggregate_datasets`` copy them; ``delete_episodes`` and ``split`` rebuild ``meta/episodes``
without them: :class:`ProvenanceLoss` says which episodes and fields were lost, and
:mod:`tacdata.dataset.restore` writes them back from the dataset the edit started from.
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from tacdata.dataset.alignment_report import AlignmentReport
from tacdata.dataset.format import PROVENANCE_COLUMN, SOURCE_HASH_COLUMN, SOURCE_ID_COLUMN, is_dataset

__all__ = ["KEPT_BY_LEROBOT", "EpisodeProvenance", "ProvenanceLoss", "SourceFile", "episode_ranges"]


@dataclass(frozen=True)
class SourceFile:
    """One file an episode was read from.

    Attributes:
        path: Its path relative to the episode's folder (or the file's own folder).
        size: Its size in bytes.
        sha256: Hex SHA-256 of its bytes.
    """

    path: str
    size: int
    sha256: str

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "size": self.size, "sha256": self.sha256}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> SourceFile:
        return cls(
            path=str(doc.get("path") or ""),
            size=int(doc.get("size") or 0),
            sha256=str(doc.get("sha256") or ""),
        )


@dataclass(frozen=True)
class EpisodeProvenance:
    """The raw episode one dataset episode was ingested from, and how.

    Attributes:
        source_id: The raw episode's id (its path relative to the source root).
        source_root: The raw episode's folder or file as ingested.
        source_hash: SHA-256 over its source files (resume skips episodes already present).
        task: The task text it was given.
        files: Every source file (path, size, SHA-256).
        alignment: The alignment report (clock; per table and per stream: held, dropped, offsets).
        video_modes: Per video feature, ``encode`` or ``copy``.
        warnings: Warnings raised while staging it.
        tacdata_version: The tacdata version that ingested it.
    """

    source_id: str
    source_root: str
    source_hash: str
    task: str = ""
    files: list[SourceFile] = field(default_factory=list)
    alignment: AlignmentReport = field(default_factory=AlignmentReport)
    video_modes: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    tacdata_version: str = ""

    def columns(self) -> dict[str, str]:
        """The episode-metadata columns that store it (strings: one parquet type per column)."""
        # id and hash have columns of their own; the rest is one JSON column
        rest = self.to_dict()
        del rest["source_id"], rest["source_hash"]
        return {
            SOURCE_ID_COLUMN: self.source_id,
            SOURCE_HASH_COLUMN: self.source_hash,
            PROVENANCE_COLUMN: json.dumps(rest, default=str),
        }

    @classmethod
    def from_columns(cls, row: Mapping[str, Any]) -> EpisodeProvenance | None:
        """The provenance in an episode row, or ``None`` when the row has none."""
        source_id, digest = row.get(SOURCE_ID_COLUMN), row.get(SOURCE_HASH_COLUMN)
        if not source_id or not digest:
            return None
        try:
            rest = json.loads(row.get(PROVENANCE_COLUMN) or "{}")
        except (TypeError, json.JSONDecodeError):
            rest = {}
        ids = {"source_id": source_id, "source_hash": digest}
        if not isinstance(rest, Mapping):
            return cls.from_dict(ids)
        try:
            return cls.from_dict({**rest, **ids})
        except (TypeError, ValueError, AttributeError):  # a damaged record: keep what names the episode
            return cls.from_dict(ids)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> EpisodeProvenance:
        """From a plain record (a ``meta/episodes`` JSON column or a legacy ``tacdata.json`` entry)."""
        alignment = doc.get("alignment")
        return cls(
            source_id=str(doc.get("source_id") or ""),
            source_root=str(doc.get("source_root") or ""),
            source_hash=str(doc.get("source_hash") or ""),
            task=str(doc.get("task") or ""),
            files=[SourceFile.from_dict(f) for f in doc.get("files") or [] if isinstance(f, Mapping)],
            alignment=AlignmentReport.from_dict(alignment if isinstance(alignment, Mapping) else {}),
            video_modes={str(k): str(v) for k, v in (doc.get("video_modes") or {}).items()},
            warnings=[str(w) for w in doc.get("warnings") or []],
            tacdata_version=str(doc.get("tacdata_version") or ""),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (``tacdata info``)."""
        return {
            "source_id": self.source_id,
            "source_root": self.source_root,
            "source_hash": self.source_hash,
            "task": self.task,
            "files": [f.to_dict() for f in self.files],
            "alignment": self.alignment.to_dict(),
            "video_modes": self.video_modes,
            "warnings": self.warnings,
            "tacdata_version": self.tacdata_version,
        }


#: Provenance fields LeRobot still holds for an episode that lost tacdata's columns.
KEPT_BY_LEROBOT = ("task",)


@dataclass(frozen=True)
class ProvenanceLoss:
    """Which episodes of a tacdata dataset lost their provenance, and which fields of it.

    Attributes:
        episodes: Episode indices without tacdata's provenance columns.
        total: Episodes in the dataset.
        lost: The provenance fields gone for those episodes.
        kept: The fields LeRobot keeps for them anyway (the task text, in its task list).
        command: The command that restores it (``--from`` omitted when the folder holding the
            dataset is one: ``lerobot-edit-dataset --root R`` writes its result into ``R``).
    """

    episodes: tuple[int, ...]
    total: int
    lost: tuple[str, ...]
    kept: tuple[str, ...] = KEPT_BY_LEROBOT
    command: str = "tacdata restore-provenance DATASET --from ORIGINAL"

    def message(self) -> str:
        """One line for ``tacdata check`` and ``tacdata info``."""
        return (
            f"{len(self.episodes)} of {self.total} episodes (episodes {episode_ranges(self.episodes)}) lost "
            f"their provenance: {', '.join(self.lost)} (their {', '.join(self.kept)} is kept in LeRobot's "
            "task list). A LeRobot edit (delete_episodes, split, or a merge of their results) rebuilt "
            "meta/episodes without tacdata's columns; layout, video descriptions and schema are intact. "
            f"Restore it from the dataset it was edited from: {self.command}"
        )

    @classmethod
    def of(cls, episodes: Sequence[int], total: int, root: Path) -> ProvenanceLoss:
        """The loss of every provenance field but those LeRobot keeps, for ``episodes`` of ``root``."""
        lost = tuple(f.name for f in fields(EpisodeProvenance) if f.name not in KEPT_BY_LEROBOT)
        command = f"tacdata restore-provenance {shlex.quote(str(root))}"
        if not is_dataset(Path(root).resolve().parent):
            command += " --from ORIGINAL"
        return cls(episodes=tuple(episodes), total=total, lost=lost, command=command)


def episode_ranges(indices: Sequence[int]) -> str:
    """``0-3, 7, 9-10``: episode indices as compact ranges."""
    parts: list[str] = []
    start = prev = indices[0]
    for i in [*indices[1:], None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        parts.append(f"{start}-{prev}" if prev > start else f"{start}")
        if i is not None:
            start = prev = i
    return ", ".join(parts)
