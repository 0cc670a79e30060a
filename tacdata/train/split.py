"""Episode-level train/validation split by a seeded hash, and a transition-weighted sampler.

The split hashes each episode's identifier with the seed, so an episode keeps its side when
other episodes are added or removed, and no frame of a validation episode leaks into training.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacdata.errors import DatasetError

__all__ = [
    "TRANSITION",
    "EpisodeSplit",
    "TransitionWeightedSampler",
    "split_episodes",
    "transition_sampler",
    "transition_weights",
]

#: Code of the ``transition`` phase in the written-back ``phases.label`` feature.
TRANSITION = 1


@dataclass(frozen=True)
class EpisodeSplit:
    """Episode indices on each side of the split, ascending."""

    train: tuple[int, ...]
    val: tuple[int, ...]


def _unit(seed: int, ident: str) -> float:
    digest = hashlib.blake2b(f"{seed}\x00{ident}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big") / 2**64


def split_episodes(
    episodes: Sequence[int],
    *,
    val_fraction: float = 0.1,
    seed: int = 0,
    ids: Mapping[int, str] | None = None,
) -> EpisodeSplit:
    """Split episodes by a seeded hash of their identifiers.

    Args:
        episodes: Episode indices to split.
        val_fraction: Expected fraction of episodes in validation (each episode independently).
        seed: Changing it gives a different, equally stable split.
        ids: Stable identifier per episode index (e.g. the source episode path); defaults
            to the index itself. Stable ids keep the split when a dataset is re-ingested.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise DatasetError(f"val_fraction={val_fraction} must be in [0, 1)")
    train: list[int] = []
    val: list[int] = []
    for ep in sorted(int(e) for e in episodes):
        ident = ids[ep] if ids is not None and ep in ids else str(ep)
        (val if _unit(seed, ident) < val_fraction else train).append(ep)
    return EpisodeSplit(tuple(train), tuple(val))


def transition_weights(is_transition: np.ndarray, *, transition_weight: float = 4.0) -> np.ndarray:
    """Per-sample weights: ``transition_weight`` for contact-transition frames, 1 elsewhere."""
    if transition_weight <= 0:
        raise DatasetError(f"transition_weight={transition_weight} must be positive")
    return np.where(np.asarray(is_transition, dtype=bool), float(transition_weight), 1.0)


class TransitionWeightedSampler:
    """Sample indices with replacement in proportion to weights, reproducibly per epoch.

    A ``torch.utils.data.DataLoader`` accepts it as ``sampler=`` (it only needs ``__iter__``
    and ``__len__``). Call :meth:`set_epoch` each epoch for a fresh, reproducible draw.
    """

    def __init__(self, weights: np.ndarray, *, num_samples: int | None = None, seed: int = 0) -> None:
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim != 1 or len(w) == 0 or (w < 0).any() or not np.isfinite(w).all() or w.sum() <= 0:
            raise DatasetError(
                "sampler weights must be a non-empty 1-D array of finite values >= 0, not all 0"
            )
        self._p = w / w.sum()
        self.num_samples = int(num_samples) if num_samples is not None else len(w)
        self.seed = seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Select the draw of epoch ``epoch``."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self.num_samples

    def __iter__(self) -> Iterator[int]:
        rng = np.random.default_rng([self.seed, self.epoch])
        yield from (int(i) for i in rng.choice(len(self._p), size=self.num_samples, p=self._p))


def transition_sampler(
    dataset: Any,
    *,
    transition_weight: float = 4.0,
    num_samples: int | None = None,
    seed: int = 0,
) -> TransitionWeightedSampler:
    """A sampler over a Stage-1/Stage-2 dataset that favours chunks starting in a transition.

    Needs the phase labels written back into the dataset (``tacdata phases DATASET --out DIR
    --write-back``); frames labelled ``transition`` get ``transition_weight``, others 1.

    Raises:
        DatasetError: The dataset has no written-back phase labels.
    """
    phase = dataset.index.phase
    if phase is None:
        raise DatasetError(
            "the dataset has no phase labels; run `tacdata phases DATASET --out DIR --write-back` first",
            file=dataset.index.root,
        )
    weights = transition_weights(
        phase[dataset.origin_rows] == TRANSITION, transition_weight=transition_weight
    )
    return TransitionWeightedSampler(weights, num_samples=num_samples, seed=seed)
