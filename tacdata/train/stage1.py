"""Stage 1 samples (video and action experts): canvas clips, relative action chunks, state.

A sample at chunk origin ``t`` of an episode holds the canvas frames at ``t + 4i``
(``i = 0..12``), the ``H = 48`` actions from ``t`` with the joints relative to the state at
``t`` and the gripper absolute, normalised, the state at ``t``, the instruction, padding
masks where the windows run past the episode end (the last frame and action repeat) and the
episode/frame indices; with a tactile mode other than ``raw`` the tactile views of the clip as
upstream's maps in [-1, 1] (``tactile``), and with ``text_cache`` upstream's cached text
context. See docs/train.md for every key.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from tqdm import tqdm

from tacdata.canvas import CanvasLayout, Tile, TileKind, compose
from tacdata.errors import DatasetError
from tacdata.train.chunk import ChunkSpec, clip_window
from tacdata.train.decode import FrameDecoder, LeRobotFrameDecoder
from tacdata.train.exclude import read_exclusions
from tacdata.train.index import VIEW_PREFIX, DatasetIndex, EpisodeInfo
from tacdata.train.normalize import (
    NormMode,
    NormStats,
    compute_norm_stats,
    load_or_compute_stats,
    stats_key,
    to_relative,
)
from tacdata.train.tactile import BaselineCache, TactileMode, TactileTransform
from tacdata.train.text import DEFAULT_CONTEXT_LEN, DEFAULT_ENCODER_ID, TextCache

__all__ = ["Stage1Dataset", "TactileSource", "default_relative_dims"]

STATS_DIR = "meta/tacdata_train"
TactileSource = Literal["canvas", "features"]


def default_relative_dims(names: Sequence[str] | None, dim: int) -> tuple[int, ...]:
    """Every action dim except those named like a gripper (the last dim when unnamed)."""
    if names is None or len(names) != dim:
        return tuple(range(dim - 1))
    return tuple(i for i, n in enumerate(names) if "gripper" not in n.lower())


class Stage1Dataset(torch.utils.data.Dataset[dict[str, Any]]):
    """Stage-1 training samples over a LeRobot v3.0 dataset (tacdata's canvas, or any with views).

    Args:
        root: Dataset folder (made by ``tacdata ingest``, or any LeRobot v3.0 dataset with
            ``visual_keys``/``tactile_keys``).
        episodes: Episode indices to sample from (all by default); see ``split_episodes``.
        exclude_episodes: Episodes left out of the samples and the statistics: a JSON list
            file (``tacdata audit --exclude-list``) or indices.
        spec: Frame count and stride and action horizon.
        normalize: Scaling of actions and state, or ``None`` for raw relative values.
        stats: Normalisation statistics; computed over the dataset's episodes (less the
            excluded ones) and cached (``meta/tacdata_train/``, or ``cache_dir``) when not given.
        relative_dims: Action dims made relative to the state; default all but the gripper.
        video_keys: Extra video features decoded at the same frames (``video.<key>``).
        tactile: Tactile mode and options (``"stress"`` default, ``"residual"``, ``"raw"``, or a
            :class:`TactileTransform` with gain, margin, blur sigma, baseline-frame count).
        tactile_source: Pixels the tactile transform sees: ``"canvas"`` (default: the tactile
            tiles of the canvas, already decoded) or ``"features"`` (the stored per-view
            tactile videos at their own size, decoded besides the canvas).
        tactile_cache_mib: Memory per process (each ``DataLoader`` worker) for the per-episode
            tactile references (256 MiB: 1024 episodes of two 128x128 canvas tiles, 52 of two
            480x640 stored views); least recently used episodes are dropped beyond it.
        visual_keys: Visual video features of a dataset without a tacdata canvas; with
            ``tactile_keys`` the canvas is composed per frame by :meth:`CanvasLayout.tiled`.
        tactile_keys: Tactile video features of such a dataset.
        view_size: Visual tile side of a composed canvas (256).
        tactile_tile: Tactile tile side of a composed canvas (128).
        text_cache: Upstream's text-embedding cache folder: adds ``context``/``context_mask``.
        prompt_template: Upstream's ``text_context_prompt_template`` (its default if ``None``).
        context_len: Upstream's ``text_context_len``.
        encoder_id: Upstream's ``text_cache_encoder_id``.
        state_key: Feature holding the proprio state.
        action_key: Feature holding the action.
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
        exclude_episodes: str | Path | Sequence[int] | None = None,
        spec: ChunkSpec | None = None,
        normalize: NormMode | str | None = NormMode.MINMAX,
        stats: NormStats | None = None,
        relative_dims: Sequence[int] | None = None,
        video_keys: Sequence[str] = (),
        tactile: TactileTransform | TactileMode | str = TactileMode.STRESS,
        tactile_source: TactileSource = "canvas",
        tactile_cache_mib: float = 256,
        visual_keys: Sequence[str] | None = None,
        tactile_keys: Sequence[str] | None = None,
        view_size: int = 256,
        tactile_tile: int = 128,
        text_cache: str | Path | None = None,
        prompt_template: str | None = None,
        context_len: int = DEFAULT_CONTEXT_LEN,
        encoder_id: str = DEFAULT_ENCODER_ID,
        state_key: str = "observation.state",
        action_key: str = "action",
        decoder: Literal["tacdata", "lerobot"] = "tacdata",
        tolerance_s: float = 1e-4,
        cache_dir: str | Path | None = None,
        progress: bool = True,
        repo_id: str | None = None,
        index: DatasetIndex | None = None,
    ) -> None:
        super().__init__()
        self.index = index or DatasetIndex.open(
            Path(root), repo_id=repo_id, state_key=state_key, action_key=action_key, require_canvas=False
        )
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
        for key in (*video_keys, *(visual_keys or ()), *(tactile_keys or ())):
            self._check_video_key(key)
        self.video_keys = tuple(video_keys)
        self.excluded = read_exclusions(exclude_episodes)
        unknown = sorted(self.excluded - set(self.index.episodes))
        if unknown:
            raise DatasetError(
                f"excluded episodes {unknown} are not in the dataset (an exclusion list of another dataset?)",
                file=self.index.root,
            )
        self.layout, self.composed = self._layout(visual_keys, tactile_keys, view_size, tactile_tile)
        self.tactile = (
            tactile if isinstance(tactile, TactileTransform) else TactileTransform(TactileMode(tactile))
        )
        self.tactile_source = self._check_source(tactile_source)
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
        self.episodes = tuple(e for e in chosen if e not in self.excluded)
        eps = [self.index.episodes[e] for e in self.episodes]
        self._origin_row = np.concatenate(
            [np.arange(e.start, e.start + e.length) for e in eps] or [np.zeros(0, np.int64)]
        ).astype(np.int64)
        self._origin_ep = np.concatenate(
            [np.full(e.length, e.index) for e in eps] or [np.zeros(0, np.int64)]
        ).astype(np.int64)
        self._layout_json = json.dumps(self.layout.to_dict()) if self.layout else ""
        self._references = BaselineCache(max_bytes=int(tactile_cache_mib * 2**20))
        self.text: TextCache | None = None
        if text_cache is not None:
            self.text = TextCache(
                text_cache,
                prompt_template=prompt_template,
                context_len=context_len,
                encoder_id=encoder_id,
                dataset=self.index.root,
            )
            used = np.unique(self.index.task_index[self._origin_row]).tolist()
            self.text.check(self.index.tasks.get(int(i), "") for i in used)
        self.epoch = 0

    # -- set-up ----------------------------------------------------------------------------
    def _check_video_key(self, key: str) -> None:
        if key not in self.index.videos:
            raise DatasetError(
                f"video feature {key!r} not in the dataset "
                f"(have: {', '.join(sorted(self.index.videos)) or 'none'})",
                file=self.index.root / "meta" / "info.json",
            )

    def _layout(
        self,
        visual_keys: Sequence[str] | None,
        tactile_keys: Sequence[str] | None,
        view_size: int,
        tactile_tile: int,
    ) -> tuple[CanvasLayout | None, bool]:
        if visual_keys is None and tactile_keys is None:
            return self.index.layout, False
        keys = [*(visual_keys or ()), *(tactile_keys or ())]
        names = {k: k.removeprefix(VIEW_PREFIX) for k in keys}
        layout = CanvasLayout.tiled(
            list(visual_keys or ()),
            list(tactile_keys or ()),
            view_size=view_size,
            tactile_size=tactile_tile,
            names=names,
        )
        return layout, True

    def _check_source(self, source: str) -> TactileSource:
        if source not in ("canvas", "features"):
            raise DatasetError(f"tactile_source={source!r} must be 'canvas' or 'features'")
        if source == "features" and not self._tactile_features():
            raise DatasetError(
                "the dataset stores no tactile video features; ingest with view features or use "
                "tactile_source='canvas'",
                file=self.index.root,
            )
        return "features" if source == "features" else "canvas"

    def _has_tactile(self) -> bool:
        """Whether there are tactile views to transform (a canvas without them has none)."""
        return bool(self._tactile_features() if self.tactile_source == "features" else self._tactile_tiles())

    def _tactile_tiles(self) -> list[Tile]:
        return self.layout.of_kind(TileKind.TACTILE) if self.layout is not None else []

    def _tactile_features(self) -> list[str]:
        """Per-view tactile video features, in canvas order."""
        if self.composed:
            return [t.source for t in self._tactile_tiles()]
        return [f.key for f in self.index.tactile_features()]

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
            excluded=sorted(self.excluded),
        )

        def compute() -> NormStats:
            eps = sorted(
                (e for e in ix.episodes.values() if e.index not in self.excluded), key=lambda e: e.index
            )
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
        self._add_clip(sample, ep, rows, self.canvas(ep, rows))
        sample["frames_is_pad"] = torch.from_numpy(pad)
        for key in self.video_keys:
            sample[f"video.{key}"] = self.frames(ep, key, rows)
        return sample

    def _add_clip(
        self,
        sample: dict[str, Any],
        ep: EpisodeInfo,
        rows: np.ndarray,
        canvas: np.ndarray,
        stack: np.ndarray | None = None,
    ) -> None:
        """``frames`` and, unless raw tiles suffice, ``tactile`` of the clip at ``rows``.

        ``stack`` is the clip's :meth:`tactile_stack` when the caller already made it.
        """
        sample["frames"] = torch.from_numpy(canvas).permute(0, 3, 1, 2)
        if self._clip_views_wanted():
            sample["tactile"] = _stack_views(self.tactile_stack(ep, rows, canvas) if stack is None else stack)

    def _clip_views_wanted(self) -> bool:
        """Whether samples carry ``tactile`` (maps, or stored views): raw canvas tiles are in ``frames``."""
        return (self.tactile.flagged or self.tactile_source == "features") and self._has_tactile()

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
        task = ix.tasks.get(int(ix.task_index[row]), "")
        out: dict[str, Any] = {
            "actions": torch.from_numpy(actions),
            "actions_is_pad": torch.from_numpy(pad),
            "state": torch.from_numpy(state_n),
            "state_abs": torch.from_numpy(state.astype(np.float32)),
            "task": task,
            "episode_index": torch.tensor(ep.index, dtype=torch.int64),
            "frame_index": torch.tensor(t, dtype=torch.int64),
            "index": torch.tensor(row, dtype=torch.int64),
            "fps": float(ix.fps),
            "layout": self._layout_json,
            "tactile_mode": self.tactile.mode.value,
        }
        if self.text is not None:
            out["context"], out["context_mask"] = self.text.load(task)
        return out

    # -- pixels ----------------------------------------------------------------------------
    def frames(self, ep: EpisodeInfo, key: str, rows: np.ndarray) -> torch.Tensor:
        """Frames of video feature ``key`` at episode frame indices ``rows``.

        Shape ``(N, 3, H, W)`` uint8 in ``torch.channels_last`` memory format: the decoder's
        RGB layout, so no transposing copy is made on the CPU (``.contiguous()`` on the GPU).
        """
        return torch.from_numpy(self._decode(ep, key, rows)).permute(0, 3, 1, 2)

    def _decode(self, ep: EpisodeInfo, key: str, rows: np.ndarray) -> np.ndarray:
        path, from_ts = ep.videos[key]
        times = from_ts + self.index.timestamp[ep.start + rows]
        return self._decoder.decode(path, times.tolist())

    def canvas(self, ep: EpisodeInfo, rows: np.ndarray) -> np.ndarray:
        """Canvas frames ``(N, H, W, 3)`` uint8 at ``rows``: decoded, or composed from the views."""
        if not self.composed:
            if not self.index.canvas_key:
                raise DatasetError(
                    "the dataset has no canvas video (not made by `tacdata ingest`); pass "
                    "visual_keys=/tactile_keys= to compose one from its camera features "
                    f"(video features: {', '.join(sorted(self.index.videos)) or 'none'})",
                    file=self.index.root,
                )
            return self._decode(ep, self.index.canvas_key, rows)
        assert self.layout is not None
        views = {t.source: self._decode(ep, t.source, rows) for t in self.layout.tiles}
        out = np.empty((len(rows), self.layout.height, self.layout.width, 3), dtype=np.uint8)
        for k in range(len(rows)):
            compose(self.layout, {key: v[k] for key, v in views.items()}, out=out[k])
        return out

    def tactile_views(
        self, ep: EpisodeInfo, rows: np.ndarray, canvas: np.ndarray | None = None
    ) -> list[np.ndarray]:
        """Each tactile view at ``rows`` as the model gets it: ``(N, h, w, C)`` per view.

        float32 in [-1, 1] for stress (``C = 1``) and residual, uint8 for raw. ``canvas`` (the
        canvas frames at ``rows``) saves decoding them again when the source is the canvas.
        """
        stack = self.tactile_stack(ep, rows, canvas)
        return [stack[:, v] for v in range(stack.shape[1])]

    def tactile_stack(
        self, ep: EpisodeInfo, rows: np.ndarray, canvas: np.ndarray | None = None
    ) -> np.ndarray:
        """The tactile views at ``rows`` as one ``(N, V, h, w, C)`` array, in canvas order.

        Each view's maps are written straight into their slot: no second copy to stack them.
        A row asked for more than once (the clip's padding repeats the last frame, offsets can
        coincide) is transformed once.
        """
        if self.tactile.flagged:
            unique, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
            if len(unique) < len(rows):
                # the tiles of each row once (not a copy of whole canvas frames), then repeated
                return self._stack(ep, unique, canvas, None if canvas is None else first)[inverse]
        return self._stack(ep, rows, canvas)

    def _stack(
        self, ep: EpisodeInfo, rows: np.ndarray, canvas: np.ndarray | None, pick: np.ndarray | None = None
    ) -> np.ndarray:
        """:meth:`tactile_stack` of distinct ``rows`` (``canvas[pick]`` their frames when given)."""
        raw = self._raw_views(ep, rows, canvas, pick)
        if any(v.shape != raw[0].shape for v in raw):
            raise DatasetError(
                f"tactile views differ in size ({', '.join(str(v.shape[1:3]) for v in raw)}); "
                "use tactile_source='canvas'"
            )
        if not self.tactile.flagged:
            return np.stack(raw, axis=1)
        refs = self._references.get((ep.index, self.tactile_source), lambda: self._episode_references(ep))
        n, h, w = raw[0].shape[:3]
        out = np.empty((n, len(raw), h, w, self.tactile.channels), dtype=np.float32)
        for v, (frames, ref) in enumerate(zip(raw, refs, strict=True)):
            self.tactile.apply(frames, ref, out=out[:, v])
        return out

    def _raw_views(
        self, ep: EpisodeInfo, rows: np.ndarray, canvas: np.ndarray | None, pick: np.ndarray | None = None
    ) -> list[np.ndarray]:
        """Each tactile view's 8-bit frames at ``rows``: views of the canvas tiles, or decoded.

        ``pick``: the frames of ``rows`` are ``canvas[pick]``; only the tiles are copied.
        """
        if self.tactile_source == "features":
            return [self._decode(ep, key, rows) for key in self._tactile_features()]
        tiles = self._tactile_tiles()
        if not tiles:
            raise DatasetError(
                "the canvas has no tactile tiles; pass tactile_keys= or tactile='raw'", file=self.index.root
            )
        if canvas is None:
            canvas, pick = self.canvas(ep, rows), None
        frames = slice(None) if pick is None else pick
        return [canvas[frames, t.y : t.y + t.h, t.x : t.x + t.w] for t in tiles]

    def _episode_references(self, ep: EpisodeInfo) -> tuple[Any, ...]:
        """Per-view references from the episode's own first frames (its segment of a shared file)."""
        first = np.arange(min(self.tactile.reference_frames, ep.length))
        return tuple(self.tactile.reference(v) for v in self._raw_views(ep, first, None))


def _stack_views(stack: np.ndarray) -> torch.Tensor:
    """``(N, V, h, w, C)`` views to a ``(N, V, C, h, w)`` tensor (channels last in memory)."""
    return torch.from_numpy(stack).permute(0, 1, 4, 2, 3)
