"""Find the episodes under a source path: the schema's layout decides, each recording on its own.

The registry (:mod:`tacdata.sources.registry`) picks a reader for one path by probing it. A
session folder needs more care than a probe:

- the schema's ``source.layout`` decides the reader of a folder, so a stray ``notes.mcap`` or
  ``metadata.yaml`` in a folder session does not turn it into an MCAP or bag session (such
  files are listed as skipped);
- each real folder is walked once, so a symlink loop (``self -> .``) cannot list an episode
  twice;
- tacdata datasets (``--out`` inside the source tree) and tacdata's own hidden staging and
  transaction folders are skipped;
- each MCAP file or bag is opened on its own when the whole folder cannot be: a truncated or
  empty recording is then a failed episode like any other, and the good ones still run;
- under the source option ``truncated: recover`` a truncated recording is cut at the
  schema's last complete control tick (:mod:`tacdata.sources.messages.recover`);
- a path or episode whose name is not valid UTF-8 (bytes Python holds as surrogates) is
  refused, an episode as a failed one: its id would have to go into UTF-8 parquet, JSON,
  reports and rerun, and cannot.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from tacdata.dataset.format import is_dataset
from tacdata.errors import SourceError, TacdataError
from tacdata.pathnames import is_utf8, shown
from tacdata.sources.base import EpisodeReader
from tacdata.sources.registry import open_episodes

if TYPE_CHECKING:
    from tacdata.schema.model import RigSchema

__all__ = ["Discovery", "discover", "no_episodes_error"]

#: Files that look like recordings of another layout (listed as skipped in a folder session).
_RECORDING_SUFFIXES = (".mcap", ".bag", ".db3")
#: Marker of tacdata's hidden sidecar folders and files (``.NAME.tacdata-staging``, ...).
_SIDECAR = ".tacdata-"


@dataclass
class Discovery:
    """What a source path holds: episodes to read, paths skipped (why), recordings that failed."""

    readers: list[EpisodeReader] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    #: Recording files (MCAP, bags) a folder-layout walk passed over, relative to the source.
    skipped_recordings: list[str] = field(default_factory=list)
    failed: list[TacdataError] = field(default_factory=list)


def discover(path: Path, schema: RigSchema) -> Discovery:
    """The episodes under ``path`` for a rig ``schema`` (see the module docstring).

    Raises:
        SourceError: ``path`` does not exist.
    """
    path = Path(path)
    if not is_utf8(str(path)):
        raise SourceError(_NOT_UTF8.format(what="source path"), file=shown(str(path)))
    if not path.exists():
        raise SourceError(f"source {path} does not exist; check the path", file=path)
    found = Discovery()
    if path.is_dir() and schema.source.layout.value == "folder":
        _folder_session(path, found)
    else:
        try:
            found.readers = list(open_episodes(path, schema=schema))
        except TacdataError as exc:
            if not path.is_dir():
                raise
            _each_recording(path, schema, found, exc)
    _refuse_not_utf8(found)
    if schema.source.layout.value != "folder":
        _recover_truncated(found.readers, schema)
    return found


def no_episodes_error(path: Path, found: Discovery, schema: RigSchema) -> SourceError:
    """The error for a source with nothing to read, naming the recordings a folder layout skipped.

    Under the default ``folder`` layout a folder of MCAP files or ROS bags holds no episode
    folders; the fix is a schema of the recordings' layout, which ``schema draft`` writes.
    """
    recordings = found.skipped_recordings
    if recordings and schema.source.layout.value == "folder":
        more = f" and {len(recordings) - 3} more" if len(recordings) > 3 else ""
        return SourceError(
            f"no episode folders, but recordings ({', '.join(recordings[:3])}{more}) that the schema's "
            "source.layout folder does not read; pass --schema with layout mcap or rosbag (`tacdata "
            f"schema draft {path}` writes one; schemas/ has examples)",
            file=path,
        )
    return SourceError(
        "no episodes found: no episode folders, MCAP files or ROS bags tacdata reads", file=path
    )


_NOT_UTF8 = "{what} is not valid UTF-8 (odd bytes shown as \\x..); rename it with UTF-8 characters"


def _refuse_not_utf8(found: Discovery) -> None:
    """Episodes named with bytes that are not UTF-8 become failures (the rest go on)."""
    for reader in [r for r in found.readers if not is_utf8(r.episode_id)]:
        found.readers.remove(reader)
        found.failed.append(
            SourceError(
                _NOT_UTF8.format(what="episode name"),
                episode=shown(reader.episode_id),
                file=shown(str(reader.root)),
            )
        )


def _recover_truncated(readers: list[EpisodeReader], schema: RigSchema) -> None:
    """Cut truncated recordings (read under ``truncated: recover``) at their last complete tick."""
    from tacdata.sources.messages.episode import MessageEpisode

    for reader in readers:
        if isinstance(reader, MessageEpisode):
            reader.recover_for(schema)  # a no-op unless the recording is truncated


def _folder_session(root: Path, found: Discovery) -> None:
    from tacdata.sources.folder.reader import FolderEpisode, is_episode_folder

    if is_episode_folder(root):
        found.readers.append(FolderEpisode(root, root=root.parent))
        return
    for folder, files in _walk(root, found):
        if is_episode_folder(folder):
            found.readers.append(FolderEpisode(folder, root=root))
            continue
        if folder != root and _looks_like_an_empty_episode(folder):
            found.skipped.append(  # an empty copy or a recorder that died at once: say so, not nothing
                f"{folder.relative_to(root)}: named like an episode but holds no metadata.json and no "
                "observation.* stream folder"
            )
        for name in files:
            if name.endswith(_RECORDING_SUFFIXES) or name == "metadata.yaml":
                found.skipped_recordings.append(str((folder / name).relative_to(root)))
                found.skipped.append(
                    f"{(folder / name).relative_to(root)}: not part of an episode folder (the schema's "
                    "source.layout is folder)"
                )
    found.readers.sort(key=lambda r: r.episode_id)


def _looks_like_an_empty_episode(folder: Path) -> bool:
    """A folder named ``episode*`` without sub-folders (so without streams)."""
    try:
        return folder.name.startswith("episode") and not any(p.is_dir() for p in folder.iterdir())
    except OSError:
        return False


def _walk(root: Path, found: Discovery) -> Iterator[tuple[Path, list[str]]]:
    """Folders under ``root`` (each real folder once), with their files; never inside episodes."""
    from tacdata.sources.folder.reader import is_episode_folder

    seen: set[tuple[int, int]] = set()
    stack = [root]
    while stack:
        folder = stack.pop()
        try:
            st = folder.stat()
        except OSError:
            continue
        if (st.st_dev, st.st_ino) in seen:
            if folder != root:
                found.skipped.append(f"{folder.relative_to(root)}: a link to a folder already walked")
            continue
        seen.add((st.st_dev, st.st_ino))
        try:
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError:
            continue
        files = [e.name for e in entries if not e.is_dir()]
        yield folder, files
        if folder != root and is_episode_folder(folder):
            continue
        for entry in reversed(entries):
            if not entry.is_dir():
                continue
            child = Path(entry.path)
            if _SIDECAR in entry.name or entry.name.endswith(".partial"):
                continue
            if is_dataset(child):
                found.skipped.append(f"{child.relative_to(root)}: a LeRobot dataset, not a raw session")
                continue
            stack.append(child)


def _each_recording(root: Path, schema: RigSchema, found: Discovery, whole: TacdataError) -> None:
    """Open every recording under ``root`` on its own; the bad ones become failed episodes."""
    from tacdata.sources.mcap.source import discover_mcap
    from tacdata.sources.messages.episode import MessageEpisode
    from tacdata.sources.rosbag.source import discover_bags

    recordings = discover_bags(root) if schema.source.layout.value == "rosbag" else discover_mcap(root)
    if not recordings:
        raise whole
    for recording in recordings:
        rel = recording.relative_to(root)
        if recording == root:  # the root is the one recording: named as its reader names it
            episode = root.stem if root.is_file() else root.name
        else:
            episode = (rel.with_suffix("") if recording.is_file() else rel).as_posix()
        try:
            readers = list(open_episodes(recording, schema=schema))
        except TacdataError as exc:
            found.failed.append(exc.with_context(episode=episode, file=str(recording)))
            continue
        for reader in readers:  # named as opening the whole folder names them
            if isinstance(reader, MessageEpisode) and rel.parent != Path():
                reader.place_under(rel.parent.as_posix())
        found.readers += readers
