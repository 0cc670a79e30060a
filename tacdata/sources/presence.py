"""Which of a schema's streams an episode lacks, said with the nearest names it has.

Checked before anything else of an episode is read (its task text, its tables), so a file of
another rig is refused for what it is missing, not for a side effect of it.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from tacdata.errors import SourceError
from tacdata.sources.base import EpisodeReader

if TYPE_CHECKING:
    from tacdata.schema.model import RigSchema

__all__ = ["nearest_names", "require_streams"]

#: At most this many names are listed in an error (a bag may hold a hundred topics).
_SHOWN = 5
_ORDER = ("tactile", "camera", "table")


def nearest_names(name: str, have: Iterable[str], *, limit: int = _SHOWN) -> str:
    """``'a', 'b' (of N)``: the names in ``have`` most like ``name``, for an error message."""
    names = sorted(set(have))
    if not names:
        return "none"
    close = difflib.get_close_matches(name, names, n=limit, cutoff=0.3)
    shown = close or names[:limit]
    more = f" (of {len(names)})" if len(names) > len(shown) else ""
    return ", ".join(repr(n) for n in shown) + more


def _draft_hint(reader: EpisodeReader) -> str:
    """``tacdata schema draft`` reads MCAP files and bags (not folder sessions)."""
    root = Path(reader.root)
    if root.suffix.lower() in (".mcap", ".bag", ".db3") or (root / "metadata.yaml").is_file():
        return f"draft one from this recording (`tacdata schema draft {root}`), "
    return ""


def require_streams(reader: EpisodeReader, schema: RigSchema, names: Iterable[str] | None = None) -> None:
    """Raise when the episode lacks a stream the schema needs (every stream not ``optional``).

    ``names``: only these schema streams (e.g. the tactile views and the gripper for phases).

    Raises:
        SourceError: Naming each missing stream (schema name and key), the nearest names the
            episode has, and the fix.
    """
    have = {s.name: s for s in reader.streams()}
    wanted = set(schema.streams) if names is None else set(names)
    missing = [
        s for s in schema.streams.values() if s.name in wanted and not s.optional and s.key not in have
    ]
    # tactile streams first: a recording without them is not a recording of a tactile rig
    missing.sort(key=lambda s: _ORDER.index(s.kind.value))
    if not missing:
        return
    first = missing[0]
    detail = f"missing stream {first.key!r}; nearest streams present: {nearest_names(first.key, have)}"
    file = getattr(reader, "root", None)
    lookup = getattr(reader, "stream", None)
    if lookup is not None:  # the reader's own wording (expected folder, nearest topics)
        try:
            lookup(first.key)
        except SourceError as exc:
            detail = exc.message
            file = exc.file or file  # the expected stream path names what is missing best
    also = f"; also missing: {', '.join(repr(s.key) for s in missing[1:4])}" if len(missing) > 1 else ""
    if len(missing) > 4:
        also += f" and {len(missing) - 4} more"
    raise SourceError(
        f"{detail}{also}. This recording does not fit schema {schema.name!r} ({first.kind.value} stream "
        f"{first.name!r}): choose another --schema (`tacdata schema list`), {_draft_hint(reader)}fix the "
        "stream keys, or mark streams `optional: true`",
        episode=reader.episode_id,
        stream=first.key,
        file=file,
    )
