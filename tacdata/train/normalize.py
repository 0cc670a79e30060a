"""Normalisation of relative action chunks and proprio state, and its exact inverse.

Joint actions are relative to the state at the chunk origin, ``a_rel[k] = action[t + k] -
state[t]`` on the ``relative_dims``; the other dims (the gripper) stay absolute. Statistics
cover every action row of every chunk window (padded rows excluded: they repeat a valid row,
so minimum and maximum are the same either way) and every state row. They are computed once
per dataset and cached next to it, keyed by everything they depend on.
"""

from __future__ import annotations

import enum
import hashlib
import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.errors import DatasetError

__all__ = [
    "FeatureStats",
    "NormMode",
    "NormStats",
    "compute_norm_stats",
    "load_or_compute_stats",
    "normalize_actions",
    "stats_key",
    "to_absolute",
    "to_relative",
    "unnormalize_actions",
]

#: Ranges (or standard deviations) below this are treated as constant dims.
EPS = 1e-8
STATS_VERSION = 1


class NormMode(enum.StrEnum):
    """How values are scaled."""

    MINMAX = "minmax"  # to [-1, 1] from the minimum and maximum
    MEANSTD = "meanstd"  # to zero mean and unit standard deviation


@dataclass(frozen=True)
class FeatureStats:
    """Per-dimension statistics of one vector quantity (float64 arrays of length ``D``)."""

    min: np.ndarray
    max: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    count: int

    def _scale_shift(self, mode: NormMode) -> tuple[np.ndarray, np.ndarray]:
        if NormMode(mode) is NormMode.MINMAX:
            half = (self.max - self.min) / 2.0
            return np.where(half > EPS, half, 1.0), (self.max + self.min) / 2.0
        return np.where(self.std > EPS, self.std, 1.0), self.mean

    def normalize(self, x: np.ndarray, mode: NormMode = NormMode.MINMAX) -> np.ndarray:
        """Scale ``x`` (``(..., D)``); min-max maps ``[min, max]`` onto ``[-1, 1]``."""
        scale, shift = self._scale_shift(mode)
        scaled: np.ndarray = ((np.asarray(x, dtype=np.float64) - shift) / scale).astype(np.float32)
        return scaled

    def unnormalize(self, x: np.ndarray, mode: NormMode = NormMode.MINMAX) -> np.ndarray:
        """Exact inverse of :meth:`normalize` (float64)."""
        scale, shift = self._scale_shift(mode)
        restored: np.ndarray = np.asarray(x, dtype=np.float64) * scale + shift
        return restored

    def to_dict(self) -> dict[str, Any]:
        return {
            "min": self.min.tolist(),
            "max": self.max.tolist(),
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "count": self.count,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FeatureStats:
        return cls(
            min=np.asarray(data["min"], dtype=np.float64),
            max=np.asarray(data["max"], dtype=np.float64),
            mean=np.asarray(data["mean"], dtype=np.float64),
            std=np.asarray(data["std"], dtype=np.float64),
            count=int(data["count"]),
        )


@dataclass(frozen=True)
class NormStats:
    """Statistics of relative action windows and of the state, with what they depend on."""

    action: FeatureStats
    state: FeatureStats
    action_horizon: int
    relative_dims: tuple[int, ...]
    key: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": STATS_VERSION,
            "key": self.key,
            "action_horizon": self.action_horizon,
            "relative_dims": list(self.relative_dims),
            "action": self.action.to_dict(),
            "state": self.state.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> NormStats:
        return cls(
            action=FeatureStats.from_dict(data["action"]),
            state=FeatureStats.from_dict(data["state"]),
            action_horizon=int(data["action_horizon"]),
            relative_dims=tuple(int(d) for d in data["relative_dims"]),
            key=str(data.get("key", "")),
        )


def to_relative(actions: np.ndarray, state: np.ndarray, relative_dims: Sequence[int]) -> np.ndarray:
    """Actions ``(..., H, D)`` relative to ``state`` ``(..., D)`` on ``relative_dims`` (float64)."""
    out = np.array(actions, dtype=np.float64)
    dims = list(relative_dims)
    out[..., dims] -= np.asarray(state, dtype=np.float64)[..., None, dims]
    return out


def to_absolute(relative: np.ndarray, state: np.ndarray, relative_dims: Sequence[int]) -> np.ndarray:
    """Inverse of :func:`to_relative`: add the chunk-origin ``state`` back on ``relative_dims``."""
    out = np.array(relative, dtype=np.float64)
    dims = list(relative_dims)
    out[..., dims] += np.asarray(state, dtype=np.float64)[..., None, dims]
    return out


def normalize_actions(relative: np.ndarray, stats: NormStats, mode: NormMode = NormMode.MINMAX) -> np.ndarray:
    """Normalise relative action chunks ``(..., H, D)`` (float32)."""
    return stats.action.normalize(relative, mode)


def unnormalize_actions(
    normalized: np.ndarray, stats: NormStats, mode: NormMode = NormMode.MINMAX
) -> np.ndarray:
    """Model output back to relative actions (float64); follow with :func:`to_absolute`."""
    return stats.action.unnormalize(normalized, mode)


class _Moments:
    """Running min, max, mean and M2 (Chan et al. parallel combination), float64."""

    def __init__(self, dim: int) -> None:
        self.min = np.full(dim, np.inf)
        self.max = np.full(dim, -np.inf)
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)
        self.n = 0

    def add(self, block: np.ndarray) -> None:
        if len(block) == 0:
            return
        n_b = len(block)
        mean_b = block.mean(axis=0)
        m2_b = ((block - mean_b) ** 2).sum(axis=0)
        n = self.n + n_b
        delta = mean_b - self.mean
        self.mean = self.mean + delta * (n_b / n)
        self.m2 = self.m2 + m2_b + delta**2 * (self.n * n_b / n)
        self.n = n
        np.minimum(self.min, block.min(axis=0), out=self.min)
        np.maximum(self.max, block.max(axis=0), out=self.max)

    def finish(self, what: str) -> FeatureStats:
        if self.n == 0:
            raise DatasetError(f"no {what} rows to compute statistics from (is the dataset empty?)")
        std = np.sqrt(self.m2 / self.n)
        return FeatureStats(self.min.copy(), self.max.copy(), self.mean.copy(), std, self.n)


def compute_norm_stats(
    episodes: Iterable[tuple[np.ndarray, np.ndarray]],
    *,
    action_horizon: int,
    relative_dims: Sequence[int],
    on_episode: Callable[[], None] | None = None,
) -> NormStats:
    """Statistics of every relative action window and every state row.

    Args:
        episodes: Per episode ``(state (n, Ds), action (n, Da))``.
        action_horizon: Chunk length ``H``.
        relative_dims: Action dims made relative to the same state dims.
        on_episode: Called after each episode (progress bars).
    """
    act: _Moments | None = None
    st: _Moments | None = None
    dims = list(relative_dims)
    for state, action in episodes:
        state = np.asarray(state, dtype=np.float64)
        action = np.asarray(action, dtype=np.float64)
        act = act or _Moments(action.shape[1])
        st = st or _Moments(state.shape[1])
        st.add(state)
        n = len(action)
        for k in range(min(action_horizon, n)):
            block = action[k:n].copy()
            block[:, dims] -= state[: n - k][:, dims]
            act.add(block)
        if on_episode is not None:
            on_episode()
    if act is None or st is None:
        raise DatasetError("no episodes to compute statistics from")
    return NormStats(
        action=act.finish("action"),
        state=st.finish("state"),
        action_horizon=action_horizon,
        relative_dims=tuple(int(d) for d in dims),
    )


def stats_key(
    *,
    content_hash: str,
    action_horizon: int,
    relative_dims: Sequence[int],
    features: Mapping[str, Sequence[str] | None],
    excluded: Sequence[int] = (),
) -> str:
    """Cache key of the statistics: dataset content, horizon, relative convention, features and
    the episodes left out (an empty exclusion list keeps the keys of earlier versions)."""
    extra = {"excluded": [int(e) for e in excluded]} if excluded else {}
    payload = json.dumps(
        {
            **extra,
            "version": STATS_VERSION,
            "content": content_hash,
            "horizon": int(action_horizon),
            "relative": [int(d) for d in relative_dims],
            "features": {k: list(v) if v is not None else None for k, v in sorted(features.items())},
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def load_or_compute_stats(
    cache_dir: Path,
    key: str,
    compute: Callable[[], NormStats],
) -> NormStats:
    """Statistics from ``cache_dir/norm_stats-<key>.json``, computing and caching them if absent.

    A cache directory that cannot be written is not an error: the statistics are returned
    uncached (and recomputed next time).
    """
    path = Path(cache_dir) / f"norm_stats-{key}.json"
    if path.is_file():
        try:
            data = json.loads(path.read_text())
            if data.get("key") == key and data.get("version") == STATS_VERSION:
                return NormStats.from_dict(data)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            pass  # a damaged cache file is recomputed and replaced
    stats = compute()
    stats = NormStats(stats.action, stats.state, stats.action_horizon, stats.relative_dims, key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(stats.to_dict(), indent=2))
        tmp.replace(path)
    except OSError:
        pass  # read-only dataset: use the statistics without caching them
    return stats
