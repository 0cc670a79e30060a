"""MCAP files as a source kind: one file per episode, or one file split at episode markers."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from tacdata.errors import SourceError
from tacdata.sources.base import EpisodeReader
from tacdata.sources.mcap.store import McapStore
from tacdata.sources.messages.markers import split_episodes
from tacdata.sources.messages.options import SourceOptions

__all__ = ["discover_mcap", "open_mcap", "probe_mcap"]

SUFFIX = ".mcap"


def probe_mcap(path: Path) -> bool:
    """An ``.mcap`` file, or a folder of them that is not a ROS 2 bag (no ``metadata.yaml``)."""
    path = Path(path)
    if path.is_file():
        return path.suffix == SUFFIX
    return path.is_dir() and bool(discover_mcap(path))


def discover_mcap(root: Path) -> list[Path]:
    """``.mcap`` files under ``root`` outside ROS 2 bag folders, sorted by path."""
    root = Path(root)
    if root.is_file():
        return [root] if root.suffix == SUFFIX else []
    bag_dirs = {p.parent for p in root.rglob("metadata.yaml")}
    return sorted(p for p in root.rglob(f"*{SUFFIX}") if p.is_file() and not (set(p.parents) & bag_dirs))


def open_mcap(
    path: Path, options: Mapping[str, Any] | SourceOptions | None = None
) -> Iterator[EpisodeReader]:
    """Yield the episodes of an MCAP file or folder of MCAP files.

    Episode ids are file paths relative to the folder, without ``.mcap`` (the file stem for a
    single file), plus ``/episode_NNNN`` when split at ``episode_marker``.
    """
    opts = SourceOptions.from_mapping(options)
    path = Path(path)
    files = discover_mcap(path)
    if not files:
        raise SourceError(f"no {SUFFIX} files under {path}", file=path)
    for file in files:
        base = file.stem if path.is_file() else file.relative_to(path).with_suffix("").as_posix()
        store = McapStore(file, truncated=opts.truncated)
        yield from split_episodes(store, base_id=base, options=opts)
