"""ROS bags as a source kind: one bag per episode, or one bag split at episode markers.

A source is a ``.bag`` file, a ROS 2 bag folder, a bare ``.db3`` file, or a folder holding any
number of those (each one an episode, ids from their relative paths without suffix). A ROS 2
bag folder is one with ``metadata.yaml``, or without it (its recorder was killed) one holding
storage files named after it (``NAME/NAME_0.db3``, ``NAME/NAME.mcap``).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from tacdata.errors import SourceError
from tacdata.sources.base import EpisodeReader
from tacdata.sources.messages.markers import split_episodes
from tacdata.sources.messages.options import SourceOptions
from tacdata.sources.rosbag.salvage import STORAGE_SUFFIXES, is_unclosed_bag
from tacdata.sources.rosbag.store import BagStore, is_bag

__all__ = ["discover_bags", "open_bags", "probe_bags"]


def discover_bags(root: Path) -> list[Path]:
    """Bags under ``root`` (``root`` itself if it is one), sorted by path."""
    root = Path(root)
    if is_bag(root):
        return [root]
    if not root.is_dir():
        return []
    candidates = [
        p for p in root.rglob("*") if p.suffix in (".bag", *STORAGE_SUFFIXES) or p.name == "metadata.yaml"
    ]
    folders = {p.parent for p in candidates if p.suffix in STORAGE_SUFFIXES or p.name == "metadata.yaml"}
    inside = {f for f in folders if (f / "metadata.yaml").is_file() or is_unclosed_bag(f)}
    files = [
        p
        for p in candidates
        if p.suffix in (".bag", ".db3") and p.is_file() and not (set(p.parents) & inside)
    ]
    return sorted([*inside, *files])


def probe_bags(path: Path) -> bool:
    """A bag, or a folder holding at least one."""
    return bool(discover_bags(path))


def open_bags(
    path: Path, options: Mapping[str, Any] | SourceOptions | None = None
) -> Iterator[EpisodeReader]:
    """Yield the episodes of a bag or a folder of bags."""
    opts = SourceOptions.from_mapping(options)
    path = Path(path)
    bags = discover_bags(path)
    if not bags:
        raise SourceError(f"no ROS bags under {path}", file=path)
    for bag in bags:
        if bag == path:
            base = path.stem if path.is_file() else path.name
        else:
            rel = bag.relative_to(path)
            base = (rel.with_suffix("") if bag.is_file() else rel).as_posix()
        store = BagStore(bag, truncated=opts.truncated, msg_paths=opts.msg_paths)
        yield from split_episodes(store, base_id=base, options=opts)
