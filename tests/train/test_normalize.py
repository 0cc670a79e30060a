"""Normalisation maths, relative/absolute conversion, window statistics and their cache."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tacdata.errors import DatasetError
from tacdata.train import NormMode, NormStats, to_absolute, to_relative, unnormalize_actions
from tacdata.train.normalize import compute_norm_stats, load_or_compute_stats, normalize_actions, stats_key

REL = tuple(range(7))


def _episodes(seed: int = 0, lengths: tuple[int, ...] = (30, 7, 55)) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for n in lengths:
        state = np.cumsum(rng.normal(0, 0.05, (n, 8)), axis=0)
        state[:, 7] = rng.uniform(0, 0.08, n)
        action = np.vstack([state[1:], state[-1:]])  # upstream: action[t] = state[t + 1]
        out.append((state, action))
    return out


def _brute_windows(episodes: list[tuple[np.ndarray, np.ndarray]], horizon: int) -> np.ndarray:
    rows = []
    for state, action in episodes:
        for t in range(len(state)):
            chunk = action[t : t + horizon]
            rows.append(to_relative(chunk, state[t], REL))
    return np.concatenate(rows)


def test_window_stats_equal_brute_force() -> None:
    eps = _episodes()
    stats = compute_norm_stats(iter(eps), action_horizon=12, relative_dims=REL)
    windows = _brute_windows(eps, 12)
    np.testing.assert_allclose(stats.action.min, windows.min(0), atol=1e-12)
    np.testing.assert_allclose(stats.action.max, windows.max(0), atol=1e-12)
    np.testing.assert_allclose(stats.action.mean, windows.mean(0), atol=1e-12)
    np.testing.assert_allclose(stats.action.std, windows.std(0), atol=1e-12)
    assert stats.action.count == len(windows)
    states = np.concatenate([s for s, _ in eps])
    np.testing.assert_allclose(stats.state.min, states.min(0))
    np.testing.assert_allclose(stats.state.std, states.std(0), atol=1e-12)
    assert stats.relative_dims == REL and stats.action_horizon == 12


def test_minmax_maps_range_to_unit_interval_and_back() -> None:
    eps = _episodes(1)
    stats = compute_norm_stats(iter(eps), action_horizon=12, relative_dims=REL)
    windows = _brute_windows(eps, 12)
    normed = normalize_actions(windows, stats)
    assert normed.dtype == np.float32
    np.testing.assert_allclose(normed.min(0), -1.0, atol=1e-6)
    np.testing.assert_allclose(normed.max(0), 1.0, atol=1e-6)
    back = unnormalize_actions(normed, stats)
    np.testing.assert_allclose(back, windows, atol=1e-6)


def test_meanstd_mode() -> None:
    eps = _episodes(2)
    stats = compute_norm_stats(iter(eps), action_horizon=12, relative_dims=REL)
    windows = _brute_windows(eps, 12)
    normed = normalize_actions(windows, stats, NormMode.MEANSTD).astype(np.float64)
    np.testing.assert_allclose(normed.mean(0), 0.0, atol=1e-5)
    np.testing.assert_allclose(normed.std(0), 1.0, atol=1e-5)
    np.testing.assert_allclose(unnormalize_actions(normed, stats, NormMode.MEANSTD), windows, atol=1e-6)


def test_relative_absolute_round_trip_and_gripper_stays_absolute() -> None:
    state, action = _episodes(3)[0]
    rel = to_relative(action[5:17], state[5], REL)
    np.testing.assert_allclose(rel[:, 7], action[5:17, 7])  # gripper absolute
    np.testing.assert_allclose(rel[:, :7], action[5:17, :7] - state[5, :7])
    np.testing.assert_allclose(to_absolute(rel, state[5], REL), action[5:17], atol=1e-12)
    batch = np.stack([to_relative(action[t : t + 4], state[t], REL) for t in range(3)])
    np.testing.assert_allclose(
        to_absolute(batch, state[:3], REL), np.stack([action[t : t + 4] for t in range(3)])
    )


def test_constant_dims_normalise_to_zero_and_invert() -> None:
    state = np.zeros((10, 2))
    action = np.zeros((10, 2))
    action[:, 1] = 0.5
    stats = compute_norm_stats(iter([(state, action)]), action_horizon=4, relative_dims=(0,))
    normed = normalize_actions(action[:4], stats)
    assert np.all(normed == 0)
    np.testing.assert_allclose(unnormalize_actions(normed, stats), action[:4])


def test_no_episodes_is_an_error() -> None:
    with pytest.raises(DatasetError, match="no episodes to compute statistics from"):
        compute_norm_stats(iter([]), action_horizon=4, relative_dims=REL)


def test_cache_is_keyed_by_what_stats_depend_on(tmp_path: Path) -> None:
    features = {"observation.state": ["a"] * 8, "action": ["a"] * 8}
    key = stats_key(content_hash="abc", action_horizon=48, relative_dims=REL, features=features)
    assert key == stats_key(content_hash="abc", action_horizon=48, relative_dims=REL, features=features)
    others = {
        stats_key(content_hash="abd", action_horizon=48, relative_dims=REL, features=features),
        stats_key(content_hash="abc", action_horizon=24, relative_dims=REL, features=features),
        stats_key(content_hash="abc", action_horizon=48, relative_dims=REL[:6], features=features),
        stats_key(content_hash="abc", action_horizon=48, relative_dims=REL, features={"action": None}),
    }
    assert key not in others and len(others) == 4
    calls = []

    def compute() -> NormStats:
        calls.append(1)
        return compute_norm_stats(iter(_episodes()), action_horizon=48, relative_dims=REL)

    first = load_or_compute_stats(tmp_path, key, compute)
    second = load_or_compute_stats(tmp_path, key, compute)
    assert len(calls) == 1
    cached = json.loads((tmp_path / f"norm_stats-{key}.json").read_text())
    assert cached["key"] == key and cached["action_horizon"] == 48
    np.testing.assert_array_equal(first.action.max, second.action.max)
    (tmp_path / f"norm_stats-{key}.json").write_text("{broken")
    load_or_compute_stats(tmp_path, key, compute)  # a damaged cache is recomputed
    assert len(calls) == 2
