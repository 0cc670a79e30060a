"""Training adapters: TacPAC Stage 1 and Stage 2 samples from tacdata LeRobot datasets.

The torch-backed names (the datasets, ``to_upstream``, ``collate``) load on first use, so
geometry, normalisation and the split import without torch.
"""

import importlib
from typing import Any

from tacdata.train.chunk import ChunkSpec
from tacdata.train.decode import FrameDecoder, LeRobotFrameDecoder
from tacdata.train.delay import WriteBackDelay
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

_LAZY = {
    "Stage1Dataset": "tacdata.train.stage1",
    "Stage2Dataset": "tacdata.train.stage2",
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
    "TokenGeometry",
    "TransitionWeightedSampler",
    "WriteBackDelay",
    "canvas_token_geometry",
    "collate",
    "normalize_actions",
    "split_episodes",
    "to_absolute",
    "to_relative",
    "to_upstream",
    "transition_sampler",
    "transition_weights",
    "unnormalize_actions",
]
