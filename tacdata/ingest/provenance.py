"""Provenance of source files: size and SHA-256 of every file, and one hash per episode."""

from __future__ import annotations

import hashlib
from pathlib import Path

from tacdata.dataset.provenance import SourceFile
from tacdata.errors import SourceError
from tacdata.sources.base import EpisodeReader

__all__ = ["file_sha256", "source_provenance"]

_CHUNK = 1 << 20


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        while chunk := fh.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


def source_provenance(reader: EpisodeReader) -> tuple[str, list[SourceFile]]:
    """The episode's source hash and the path, size and SHA-256 of each of its files.

    The hash covers the episode's own name (last part of its id: several episodes may share
    one MCAP file), each file's path relative to the episode root, size and content, so the
    same recording found under another root or copied elsewhere hashes the same.
    """
    root = Path(reader.root)
    base = root if root.is_dir() else root.parent
    files: list[SourceFile] = []
    episode_hash = hashlib.sha256(f"episode:{Path(reader.episode_id).name}\n".encode())
    for path in sorted(reader.source_files()):
        try:
            digest = file_sha256(path)
            size = path.stat().st_size
        except OSError as exc:
            raise SourceError(
                f"cannot read source file ({exc})", episode=reader.episode_id, file=path
            ) from exc
        try:
            rel = path.relative_to(base).as_posix()
        except ValueError:
            rel = path.as_posix()
        files.append(SourceFile(path=rel, size=size, sha256=digest))
        episode_hash.update(f"{rel}\0{size}\0{digest}\n".encode())
    return episode_hash.hexdigest(), files
