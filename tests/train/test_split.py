"""Seeded-hash episode split and the transition-weighted sampler."""

from __future__ import annotations

import numpy as np
import pytest

from tacdata.errors import DatasetError
from tacdata.train import TransitionWeightedSampler, split_episodes, transition_weights


def test_split_is_disjoint_complete_and_reproducible() -> None:
    eps = list(range(200))
    a = split_episodes(eps, val_fraction=0.2, seed=1)
    b = split_episodes(list(reversed(eps)), val_fraction=0.2, seed=1)
    assert a == b
    assert set(a.train).isdisjoint(a.val) and sorted(a.train + a.val) == eps
    assert 20 <= len(a.val) <= 60
    assert split_episodes(eps, val_fraction=0.2, seed=2) != a


def test_split_is_stable_when_episodes_are_added() -> None:
    small = split_episodes(range(50), val_fraction=0.3, seed=0)
    big = split_episodes(range(120), val_fraction=0.3, seed=0)
    assert set(small.val) == set(big.val) & set(range(50))


def test_split_by_stable_ids() -> None:
    ids = {0: "2025-01-15/operator_a/episode_0000", 1: "2025-01-15/operator_a/episode_0001"}
    by_id = split_episodes([0, 1], val_fraction=0.5, seed=0, ids=ids)
    renumbered = split_episodes([5, 9], val_fraction=0.5, seed=0, ids={5: ids[0], 9: ids[1]})
    assert [e in by_id.val for e in (0, 1)] == [e in renumbered.val for e in (5, 9)]


def test_split_fraction_out_of_range() -> None:
    with pytest.raises(DatasetError, match=r"val_fraction=1.0 must be in \[0, 1\)"):
        split_episodes([0, 1], val_fraction=1.0)


def test_sampler_over_weights_transitions_reproducibly() -> None:
    is_transition = np.zeros(1000, dtype=bool)
    is_transition[:100] = True
    weights = transition_weights(is_transition, transition_weight=9.0)
    sampler = TransitionWeightedSampler(weights, num_samples=4000, seed=3)
    draw = list(sampler)
    assert len(draw) == len(sampler) == 4000
    share = np.mean(np.asarray(draw) < 100)
    assert 0.45 < share < 0.55  # 100*9 / (100*9 + 900) = 0.5
    assert draw == list(TransitionWeightedSampler(weights, num_samples=4000, seed=3))
    sampler.set_epoch(1)
    assert list(sampler) != draw


def test_sampler_rejects_bad_weights() -> None:
    with pytest.raises(DatasetError, match="sampler weights must be a non-empty 1-D array"):
        TransitionWeightedSampler(np.zeros(3))
    with pytest.raises(DatasetError, match="transition_weight=0 must be positive"):
        transition_weights(np.ones(3, dtype=bool), transition_weight=0)
