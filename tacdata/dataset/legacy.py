"""``meta/tacdata.json``, the file older tacdata versions kept everything in, as a derived mirror.

Written after each commit from what :class:`~tacdata.dataset.reader.TacdataDataset` reads
(``info.json`` entries and ``meta/episodes`` columns), for readers not yet moved to the owner.
LeRobot's tools do not copy it; nothing may treat it as the source of truth.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tacdata.dataset.format import LEGACY_META_FILE
from tacdata.dataset.reader import TacdataDataset

__all__ = ["legacy_document", "write_legacy_meta"]


def legacy_document(dataset: TacdataDataset) -> dict[str, Any]:
    """The ``meta/tacdata.json`` document of a dataset, in the old layout."""
    layout = dataset.layout
    schema = dataset.schema
    episodes = []
    for ep in dataset.episodes:
        prov = dataset.provenance(ep)
        record: dict[str, Any] = {"episode_index": ep.index, "length": ep.length}
        if prov is not None:
            record |= prov.to_dict()
        episodes.append(record)
    versions = [e.get("tacdata_version") for e in episodes if e.get("tacdata_version")]
    return {
        "tacdata_version": versions[-1] if versions else "",
        "canvas": layout.to_dict() if layout is not None else None,
        "canvas_key": dataset.canvas_key,
        "video_features": {k: v.describe() for k, v in dataset.videos.items()},
        "schema": schema.to_dict() if schema is not None else None,
        "episodes": episodes,
    }


def write_legacy_meta(root: Path) -> None:
    """Rewrite ``meta/tacdata.json`` of the dataset at ``root`` (atomically)."""
    path = Path(root) / LEGACY_META_FILE
    document = legacy_document(TacdataDataset.open(Path(root)))
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(document, indent=1))
    tmp.replace(path)
