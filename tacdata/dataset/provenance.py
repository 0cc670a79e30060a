"""Where each episode of a tacdata dataset came from: its row of ``meta/episodes`` columns.

Written through LeRobot's own ``save_episode`` as extra episode-metadata columns
(:data:`~tacdata.dataset.format.SOURCE_ID_COLUMN`, ...): LeRobot's ``remove_feature`` and
``aggregate_datasets`` copy them; ``delete_episodes`` and ``split`` rebuild ``meta/episodes``
without them, and the reader reports those episodes as having no provenance.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from tacdata.dataset.format import PROVENANCE_COLUMN, SOURCE_HASH_COLUMN, SOURCE_ID_COLUMN

__all__ = ["EpisodeProvenance"]


@dataclass(frozen=True)
class EpisodeProvenance:
    """The raw episode one dataset episode was ingested from, and how.

    Attributes:
        source_id: The raw episode's id (its path relative to the source root).
        source_root: The raw episode's folder or file as ingested.
        source_hash: SHA-256 over its source files (resume skips episodes already present).
        task: The task text it was given.
        files: ``[{"path", "size", "sha256"}]`` of every source file.
        alignment: The alignment report (per stream: held, dropped, offsets).
        video_modes: Per video feature, ``encode`` or ``copy``.
        warnings: Warnings raised while staging it.
        tacdata_version: The tacdata version that ingested it.
    """

    source_id: str
    source_root: str
    source_hash: str
    task: str = ""
    files: list[dict[str, Any]] = field(default_factory=list)
    alignment: dict[str, Any] = field(default_factory=dict)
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
        return cls.from_dict({**rest, "source_id": source_id, "source_hash": digest})

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> EpisodeProvenance:
        """From a plain record (a ``meta/episodes`` JSON column or a legacy ``tacdata.json`` entry)."""
        return cls(
            source_id=str(doc.get("source_id") or ""),
            source_root=str(doc.get("source_root") or ""),
            source_hash=str(doc.get("source_hash") or ""),
            task=str(doc.get("task") or ""),
            files=list(doc.get("files") or []),
            alignment=dict(doc.get("alignment") or {}),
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
            "files": self.files,
            "alignment": self.alignment,
            "video_modes": self.video_modes,
            "warnings": self.warnings,
            "tacdata_version": self.tacdata_version,
        }
