"""Training adapters: TacPAC Stage 1 and Stage 2 samples from tacdata LeRobot datasets.

The torch-backed names (the datasets, ``to_upstream``, ``collate``) load on first use, so
geometry, normalisation and the split import without torch.
"""

import importlib
from typing import Any

from tacdata.train.chunk import ChunkSpec
from tacdata.train.decode import FrameDecoder, LeRobotFrameDecoder
from tacdata.train.delay import WriteBackDelay
from tacdata.train.exclude import read_exclusions
from tacdata.train.geometry import TokenGeometry, canvas_token_geometry
from tacdata.train.index import DatasetIndex
from tacdata.train.normalize import (
    FeatureStats,
    NormMode,
    NormStats,
    normalize_actions,
    to_absolute,
    to_relative,
    unnormalize_actions,
)
from tacdata.train.split import (
    EpisodeSplit,
    TransitionWeightedSampler,
    split_episodes,
    transition_sampler,
    transition_weights,
)
from tacdata.train.tactile import TactileMode, TactileTransform
from tacdata.train.text import TextCache, format_prompt, text_cache_path

_LAZY = {
    "Stage1Dataset": "tacdata.train.stage1",
    "Stage2Dataset": "tacdata.train.stage2",
    "UpstreamDataset": "tacdata.train.upstream",
    "collate": "tacdata.train.upstream",
    "to_upstream": "tacdata.train.upstream",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tacdata.train' has no attribute {name!r}")


__all__ = [
    "ChunkSpec",
    "DatasetIndex",
    "EpisodeSplit",
    "FeatureStats",
    "FrameDecoder",
    "LeRobotFrameDecoder",
    "NormMode",
    "NormStats",
    "Stage1Dataset",
    "Stage2Dataset",
    "TactileMode",
    "TactileTransform",
    "TextCache",
    "TokenGeometry",
    "TransitionWeightedSampler",
    "UpstreamDataset",
    "WriteBackDelay",
    "canvas_token_geometry",
    "collate",
    "format_prompt",
    "normalize_actions",
    "read_exclusions",
    "split_episodes",
    "text_cache_path",
    "to_absolute",
    "to_relative",
    "to_upstream",
    "transition_sampler",
    "transition_weights",
    "unnormalize_actions",
]
