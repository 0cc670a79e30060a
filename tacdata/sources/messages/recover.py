"""Recover a truncated recording to its last complete control tick (``truncated: recover``).

A recorder killed mid-write leaves every stream cut at a slightly different point: the last
chunk holds a few more joint states than eef poses, one camera's last frame but not the
other's. Read as it is, such an episode fails on row counts or on frames missing at its end.
:func:`complete_ticks` finds the last control tick of a rig schema for which every required
stream has data (within the schema's tolerance) and says how many rows or frames each stream
keeps, so that every stream ends at that tick.

The clock follows the schema as ingest reads it (:mod:`tacdata.ingest.numeric`): a table's
rows (the other tables then need one row per tick), a camera's frames, or a fixed-rate grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tacdata.align import fixed_grid
from tacdata.errors import SourceError, TacdataError
from tacdata.sources.base import StreamKind

if TYPE_CHECKING:
    from tacdata.schema.model import RigSchema
    from tacdata.sources.messages.episode import MessageEpisode

__all__ = ["Recovery", "complete_ticks"]


@dataclass(frozen=True)
class Recovery:
    """Where a truncated recording was cut.

    Attributes:
        keep: Per topic, the rows or frames kept (from the start).
        ticks: Control ticks kept.
        note: One line for the episode's provenance: the cut time and what each stream lost.
    """

    keep: dict[str, int]
    ticks: int
    note: str


def complete_ticks(episode: MessageEpisode, schema: RigSchema) -> Recovery:
    """The cut of ``episode`` (read whole, up to the truncation) at its last complete tick.

    Raises:
        SourceError: No control tick has data of every required stream (nothing to recover).
    """
    tol = _tolerance_ns(schema)
    tables = {s.name for s in episode.streams() if s.kind is StreamKind.TABLE}
    times = _stream_times(episode)
    required = _required(schema, times)
    ticks, index_tables = _ticks(episode, schema, times, required)
    last = len(ticks) - 1
    for topic in required:
        t = times[topic]
        if topic in index_tables:
            last = min(last, len(t) - 1)  # one row per tick
        elif len(t):  # matched by time: the stream must reach the tick (within tolerance)
            last = min(last, int(np.searchsorted(ticks, int(t[-1]) + tol, side="right")) - 1)
        else:
            last = -1
    if last < 0:
        short = min(required, key=lambda k: int(times[k][-1]) if len(times[k]) else -1)
        raise SourceError(
            "truncated recording: no control tick has data of every required stream, nothing to "
            f"recover (stream {short} ends first)",
            episode=episode.episode_id,
            stream=short,
            file=episode.root,
        )
    cut_ns = int(ticks[last])
    keep: dict[str, int] = {}
    for topic, t in times.items():
        if topic in index_tables:
            keep[topic] = min(len(t), last + 1)
        else:
            keep[topic] = int(np.searchsorted(t, cut_ns + tol, side="right"))
    lost = [
        f"{topic} {len(times[topic]) - n} {'rows' if topic in tables else 'frames'}"
        for topic, n in keep.items()
        if n < len(times[topic])
    ]
    start = int(ticks[0])
    note = (
        f"truncated recording recovered to its last complete control tick: {last + 1} of the "
        f"{len(ticks)} ticks read, t={(cut_ns - start) / 1e9:.3f} s; cut after it: "
        + (", ".join(lost) or "nothing")
    )
    return Recovery(keep=keep, ticks=last + 1, note=note)


def _tolerance_ns(schema: RigSchema) -> int:
    tol_s = schema.alignment.tolerance_s
    return round(tol_s * 1e9) if tol_s is not None else round(1e9 / schema.fps / 2)


def _stream_times(episode: MessageEpisode) -> dict[str, np.ndarray]:
    """Sorted row or frame times of every readable stream topic (one pass over the recording)."""
    times: dict[str, np.ndarray] = {}
    for info in episode.streams():
        try:
            if info.kind is StreamKind.TABLE:
                t = episode.read_table(info.name).time_ns
            else:
                t = episode.frame_times_ns(info.name)
        except TacdataError:
            continue  # a stream that does not read fails its episode later, with its own message
        if t is not None:
            times[info.name] = np.sort(np.asarray(t, dtype=np.int64))
    return times


def _ticks(
    episode: MessageEpisode, schema: RigSchema, times: dict[str, np.ndarray], required: list[str]
) -> tuple[np.ndarray, set[str]]:
    """The clock's tick times, and the tables matched to it row by row (not by time)."""
    clock = schema.clock.stream
    if clock is not None:
        key = schema.stream(clock).key
        ticks = times.get(key)
        if ticks is None or not len(ticks):
            raise SourceError(
                "truncated recording: the clock stream has no data before the cut, nothing to recover",
                episode=episode.episode_id,
                stream=key,
                file=episode.root,
            )
        if schema.clock_kind is StreamKind.TABLE:
            tables = {schema.stream(c.stream).key for f in schema.features.values() for c in f.columns}
            return ticks, {k for k in {*tables, key} if k in times}
        return ticks, set()
    spans = [times[k] for k in required if len(times[k])]  # the grid spans what every stream covers
    if not spans:
        return np.zeros(0, dtype=np.int64), set()
    start, end = max(int(t[0]) for t in spans), min(int(t[-1]) for t in spans)
    return fixed_grid(start, max(start, end), float(schema.clock.rate or schema.fps)), set()


def _required(schema: RigSchema, times: dict[str, np.ndarray]) -> list[str]:
    """Topics every tick needs: the feature tables, the clock, the views (those recorded)."""
    names = {c.stream for f in schema.features.values() for c in f.columns}
    names |= {v.stream for v in schema.views.values()}
    if schema.clock.stream is not None:
        names.add(schema.clock.stream)
    keys = {schema.stream(n).key for n in names}
    return sorted(k for k in keys if k in times)
