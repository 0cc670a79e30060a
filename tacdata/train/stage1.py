"""Stage 1 samples (video and action experts): canvas clips, relative action chunks, state.

A sample at chunk origin ``t`` of an episode holds the canvas frames at ``t + 4i``
(``i = 0..12``), the ``H = 48`` actions from ``t`` with the joints relative to the state at
``t`` and the gripper absolute, normalised, the state at ``t``, the instruction, padding
masks where the windows run past the episode end (the last frame and action repeat) and the
episode/frame indices. See docs/train.md for every key.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from tqdm import tqdm

from tacdata.errors import DatasetError
from tacdata.train.chunk import ChunkSpec, clip_window
from tacdata.train.decode import FrameDecoder, LeRobotFrameDecoder
from tacdata.train.index import DatasetIndex, EpisodeInfo
from tacdata.train.normalize import (
    NormMode,
    NormStats,
    compute_norm_stats,
    load_or_compute_stats,
    stats_key,
    to_relative,
)

__all__ = ["Stage1Dataset", "default_relative_dims"]

STATS_DIR = "meta/tacdata_train"


def default_relative_dims(names: Sequence[str] | None, dim: int) -> tuple[int, ...]:
    """Every action dim except those named like a gripper (the last dim when unnamed)."""
    if names is None or len(names) != dim:
        return tuple(range(dim - 1))
    return tuple(i for i, n in enumerate(names) if "gripper" not in n.lower())


class Stage1Dataset(torch.utils.data.Dataset[dict[str, Any]]):
    """Stage-1 training samples over a tacdata LeRobot dataset.

    Args:
        root: Dataset folder (made by ``tacdata ingest``).
        episodes: Episode indices to sample from (all by default); see ``split_episodes``.
        spec: Frame count and stride and action horizon.
        normalize: Scaling of actions and state, or ``None`` for raw relative values.
        stats: Normalisation statistics; computed over the whole dataset and cached
            (``meta/tacdata_train/``, or ``cache_dir``) when not given.
        relative_dims: Action dims made relative to the state; default all but the gripper.
        video_keys: Extra video features decoded at the same frames (``video.<key>``).
        decoder: ``"tacdata"`` (fast, identical frames) or ``"lerobot"`` (LeRobot's pyav path).
        tolerance_s: Maximum distance between a row timestamp and the frame decoded for it.
        cache_dir: Where statistics are cached instead of inside the dataset.
        progress: Show a progress bar while statistics are computed.
        repo_id: LeRobot repo id (any string works for a local dataset).
        index: A :class:`DatasetIndex` already opened (to share one between datasets).
    """

    def __init__(
        self,
        root: str | Path,
        *,
        episodes: Sequence[int] | None = None,
        spec: ChunkSpec | None = None,
        normalize: NormMode | str | None = NormMode.MINMAX,
        stats: NormStats | None = None,
        relative_dims: Sequence[int] | None = None,
        video_keys: Sequence[str] = (),
        decoder: Literal["tacdata", "lerobot"] = "tacdata",
        tolerance_s: float = 1e-4,
        cache_dir: str | Path | None = None,
        progress: bool = True,
        repo_id: str | None = None,
        index: DatasetIndex | None = None,
    ) -> None:
        super().__init__()
        self.index = index or DatasetIndex.open(Path(root), repo_id=repo_id)
        self.spec = spec or ChunkSpec()
        if normalize is not None and normalize not in set(NormMode):
            raise DatasetError(f"normalize={normalize!r} must be 'minmax', 'meanstd' or None")
        if decoder not in ("tacdata", "lerobot"):
            raise DatasetError(f"decoder={decoder!r} must be 'tacdata' or 'lerobot'")
        self.normalize = NormMode(normalize) if normalize is not None else None
        dim = self.index.action.shape[1]
        self.relative_dims = (
            tuple(int(d) for d in relative_dims)
            if relative_dims is not None
            else default_relative_dims(self.index.names(self.index.action_key), dim)
        )
        self._check_dims()
        for key in video_keys:
            if key not in self.index.videos:
                raise DatasetError(
                    f"video feature {key!r} not in the dataset "
                    f"(have: {', '.join(sorted(self.index.videos))})",
                    file=self.index.root,
                )
        self.video_keys = tuple(video_keys)
        self.stats = stats or self._stats(cache_dir, progress)
        if (self.stats.action_horizon, self.stats.relative_dims) != (
            self.spec.action_horizon,
            self.relative_dims,
        ):
            raise DatasetError(
                f"stats were computed for horizon {self.stats.action_horizon} and relative dims "
                f"{list(self.stats.relative_dims)}, but this dataset uses {self.spec.action_horizon} and "
                f"{list(self.relative_dims)}; pass matching stats or none (they are computed and cached)"
            )
        self._decoder: FrameDecoder | LeRobotFrameDecoder = (
            FrameDecoder(tolerance_s=tolerance_s)
            if decoder == "tacdata"
            else LeRobotFrameDecoder(tolerance_s=tolerance_s)
        )
        chosen = sorted(self.index.episodes) if episodes is None else sorted(int(e) for e in episodes)
        missing = [e for e in chosen if e not in self.index.episodes]
        if missing:
            raise DatasetError(f"episodes {missing} are not in the dataset", file=self.index.root)
        self.episodes = tuple(chosen)
        eps = [self.index.episodes[e] for e in chosen]
        self._origin_row = np.concatenate(
            [np.arange(e.start, e.start + e.length) for e in eps] or [np.zeros(0, np.int64)]
        ).astype(np.int64)
        self._origin_ep = np.concatenate(
            [np.full(e.length, e.index) for e in eps] or [np.zeros(0, np.int64)]
        ).astype(np.int64)
        self._layout_json = json.dumps(self.index.layout.to_dict()) if self.index.layout else ""
        self.epoch = 0

    # -- set-up ----------------------------------------------------------------------------
    def _check_dims(self) -> None:
        ds, da = self.index.state.shape[1], self.index.action.shape[1]
        bad = [d for d in self.relative_dims if not 0 <= d < min(ds, da)]
        if bad:
            raise DatasetError(
                f"relative_dims {bad} outside the state ({ds}) / action ({da}) dims", file=self.index.root
            )
        n = len(self.index.state)
        for ep in self.index.episodes.values():
            if ep.length <= 0 or ep.start < 0 or ep.start + ep.length > n:
                raise DatasetError(
                    f"episode {ep.index} claims rows {ep.start}..{ep.start + ep.length} but the data has "
                    f"{n} rows; run `tacdata check`",
                    file=self.index.root,
                )

    def _stats(self, cache_dir: str | Path | None, progress: bool) -> NormStats:
        ix = self.index
        key = stats_key(
            content_hash=ix.content_hash(),
            action_horizon=self.spec.action_horizon,
            relative_dims=self.relative_dims,
            features={ix.state_key: ix.names(ix.state_key), ix.action_key: ix.names(ix.action_key)},
        )

        def compute() -> NormStats:
            eps = sorted(ix.episodes.values(), key=lambda e: e.index)
            with tqdm(total=len(eps), desc="normalisation stats", unit="ep", disable=not progress) as bar:

                def tick() -> None:
                    bar.update(1)

                return compute_norm_stats(
                    (
                        (ix.state[e.start : e.start + e.length], ix.action[e.start : e.start + e.length])
                        for e in eps
                    ),
                    action_horizon=self.spec.action_horizon,
                    relative_dims=self.relative_dims,
                    on_episode=tick,
                )

        return load_or_compute_stats(Path(cache_dir) if cache_dir else ix.root / STATS_DIR, key, compute)

    # -- samples ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._origin_row)

    @property
    def origin_rows(self) -> np.ndarray:
        """Dataset row of each sample's chunk origin (``(len(self),)`` int64)."""
        return self._origin_row

    def set_epoch(self, epoch: int) -> None:
        """Select the epoch (Stage 2 draws its offsets per epoch; Stage 1 ignores it)."""
        self.epoch = int(epoch)

    def locate(self, i: int) -> tuple[EpisodeInfo, int]:
        """The episode and frame index within it of sample ``i``."""
        if not -len(self) <= i < len(self):
            raise IndexError(f"sample {i} out of range for {len(self)} samples")
        row = int(self._origin_row[i])
        ep = self.index.episodes[int(self._origin_ep[i])]
        return ep, row - ep.start

    def __getitem__(self, i: int) -> dict[str, Any]:
        ep, t = self.locate(int(i))
        sample = self._numeric(ep, t)
        rows, pad = clip_window(t, self.spec.frame_offsets, ep.length)
        frames = self.frames(ep, self.index.canvas_key, rows)
        sample["frames"] = frames
        sample["frames_is_pad"] = torch.from_numpy(pad)
        for key in self.video_keys:
            sample[f"video.{key}"] = self.frames(ep, key, rows)
        return sample

    def _numeric(self, ep: EpisodeInfo, t: int) -> dict[str, Any]:
        ix = self.index
        row = ep.start + t
        steps, pad = clip_window(t, np.arange(self.spec.action_horizon), ep.length)
        state = ix.state[row]
        rel = to_relative(ix.action[ep.start + steps], state, self.relative_dims)
        if self.normalize is not None:
            actions = self.stats.action.normalize(rel, self.normalize)
            state_n = self.stats.state.normalize(state, self.normalize)
        else:
            actions, state_n = rel.astype(np.float32), state.astype(np.float32)
        return {
            "actions": torch.from_numpy(actions),
            "actions_is_pad": torch.from_numpy(pad),
            "state": torch.from_numpy(state_n),
            "state_abs": torch.from_numpy(state.astype(np.float32)),
            "task": ix.tasks.get(int(ix.task_index[row]), ""),
            "episode_index": torch.tensor(ep.index, dtype=torch.int64),
            "frame_index": torch.tensor(t, dtype=torch.int64),
            "index": torch.tensor(row, dtype=torch.int64),
            "fps": float(ix.fps),
            "layout": self._layout_json,
        }

    def frames(self, ep: EpisodeInfo, key: str, rows: np.ndarray) -> torch.Tensor:
        """Frames of video feature ``key`` at episode frame indices ``rows``.

        Shape ``(N, 3, H, W)`` uint8 in ``torch.channels_last`` memory format: the decoder's
        RGB layout, so no transposing copy is made on the CPU (``.contiguous()`` on the GPU).
        """
        path, from_ts = ep.videos[key]
        times = from_ts + self.index.timestamp[ep.start + rows]
        images = self._decoder.decode(path, times.tolist())
        return torch.from_numpy(images).permute(0, 3, 1, 2)
