"""The owner of tacdata's on-disk format, and checks and summaries of LeRobot datasets.

:class:`TacdataDataset` reads a dataset (metadata, canvas layout, video features, episodes
and their video segments, provenance), :class:`TacdataWriter` creates one or appends to it,
:mod:`tacdata.dataset.format` names every file, key and column, and
:mod:`tacdata.dataset.lerobot` holds every use of LeRobot's internals. Names are imported on
first use, so that low-level modules (``tacdata.canvas``, ...) may use the format constants.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tacdata.dataset.alignment_report import AlignmentReport
    from tacdata.dataset.check import check_dataset
    from tacdata.dataset.features import TactileMode, VideoFeature, VideoKind
    from tacdata.dataset.info import dataset_info, format_info
    from tacdata.dataset.meta import DatasetMeta, read_meta
    from tacdata.dataset.provenance import EpisodeProvenance, ProvenanceLoss, SourceFile
    from tacdata.dataset.reader import Episode, TacdataDataset
    from tacdata.dataset.report import CheckReport, Finding, Level
    from tacdata.dataset.restore import RestoreResult, restore_provenance
    from tacdata.dataset.writer import NewEpisode, TacdataWriter

__all__ = [
    "AlignmentReport",
    "CheckReport",
    "DatasetMeta",
    "Episode",
    "EpisodeProvenance",
    "Finding",
    "Level",
    "NewEpisode",
    "ProvenanceLoss",
    "RestoreResult",
    "SourceFile",
    "TacdataDataset",
    "TacdataWriter",
    "TactileMode",
    "VideoFeature",
    "VideoKind",
    "check_dataset",
    "dataset_info",
    "format_info",
    "read_meta",
    "restore_provenance",
]

_WHERE = {
    "AlignmentReport": "alignment_report",
    "CheckReport": "report",
    "DatasetMeta": "meta",
    "Episode": "reader",
    "EpisodeProvenance": "provenance",
    "Finding": "report",
    "Level": "report",
    "NewEpisode": "writer",
    "ProvenanceLoss": "provenance",
    "RestoreResult": "restore",
    "SourceFile": "provenance",
    "TacdataDataset": "reader",
    "TacdataWriter": "writer",
    "TactileMode": "features",
    "VideoFeature": "features",
    "VideoKind": "features",
    "check_dataset": "check",
    "dataset_info": "info",
    "format_info": "info",
    "read_meta": "meta",
    "restore_provenance": "restore",
}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'tacdata.dataset' has no attribute {name!r}")
    return getattr(importlib.import_module(f"tacdata.dataset.{_WHERE[name]}"), name)
