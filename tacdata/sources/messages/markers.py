"""Split one long recording into episodes at a marker topic.

Markers: ``std_msgs/Bool`` (a recording flag: its rising edge starts an episode, its falling
edge stops it; repeated values are ignored, so a flag republished at 1 Hz works) or
``std_msgs/String`` (``start``/``begin`` and ``stop``/``end``, case-insensitive). Times are
log times. An episode whose stop marker never comes is returned as a defective episode whose
reads fail, so it can never be ingested half-recorded.
"""

from __future__ import annotations

from tacdata.errors import SourceError
from tacdata.sources.messages.episode import OPEN_END, MessageEpisode
from tacdata.sources.messages.fields import get
from tacdata.sources.messages.options import SourceOptions, TruncatedPolicy
from tacdata.sources.messages.store import MessageStore
from tacdata.sources.messages.types import normalize_type

__all__ = ["split_episodes"]

_START = {"start", "begin", "true", "1"}
_STOP = {"stop", "end", "false", "0"}


def split_episodes(store: MessageStore, *, base_id: str, options: SourceOptions) -> list[MessageEpisode]:
    """The episodes of ``store`` delimited by ``options.episode_marker``.

    Raises:
        SourceError: The marker topic is missing, of the wrong type, holds an unknown command,
            or starts no episode at all.
    """
    marker = options.episode_marker
    if marker is None:
        return [MessageEpisode(store, episode_id=base_id, options=options)]
    topics = store.topics()
    info = topics.get(marker)
    if info is None:
        raise SourceError(
            f"episode marker topic {marker!r} is not in the recording; topics: {', '.join(sorted(topics))}",
            episode=base_id,
            stream=marker,
            file=store.path,
        )
    mtype = normalize_type(info.msgtype)
    if mtype not in ("std_msgs/Bool", "std_msgs/String"):
        raise SourceError(
            f"episode marker must be std_msgs/Bool or std_msgs/String, found {info.msgtype}",
            episode=base_id,
            stream=marker,
            file=store.path,
        )
    events: list[tuple[int, bool]] = []
    for raw in store.messages([marker]):
        value = get(store.decode(raw), "data")
        if mtype == "std_msgs/Bool":
            events.append((raw.log_time_ns, bool(value)))
            continue
        text = str(value).strip().lower()
        if text not in _START | _STOP:
            raise SourceError(
                f"marker message {value!r} is neither start nor stop (expected one of "
                f"{', '.join(sorted(_START | _STOP))})",
                episode=base_id,
                stream=marker,
                file=store.path,
                time_s=(raw.log_time_ns - store.start_ns()) / 1e9,
            )
        events.append((raw.log_time_ns, text in _START))
    events.sort(key=lambda e: e[0])
    episodes: list[MessageEpisode] = []
    start: int | None = None
    for t, on in events:
        if on and start is None:
            start = t
        elif not on and start is not None:
            episodes.append(_episode(store, base_id, len(episodes), options, (start, t + 1)))
            start = None
    if start is not None:
        defect: str | None = (
            f"episode starts at t={(start - store.start_ns()) / 1e9:.3f}s but the recording ends before its "
            f"stop marker on {marker}: the episode is incomplete and is not read"
        )
        if getattr(store, "truncated", False) and options.truncated is TruncatedPolicy.RECOVER:
            defect = None  # the recorder was killed mid-episode: recovered up to its last complete tick
        episodes.append(_episode(store, base_id, len(episodes), options, (start, OPEN_END), defect))
    if not episodes:
        raise SourceError(
            f"marker topic {marker!r} starts no episode ({len(events)} marker messages)",
            episode=base_id,
            stream=marker,
            file=store.path,
        )
    return episodes


def _episode(
    store: MessageStore,
    base_id: str,
    k: int,
    options: SourceOptions,
    window: tuple[int, int],
    defect: str | None = None,
) -> MessageEpisode:
    return MessageEpisode(
        store, episode_id=f"{base_id}/episode_{k:04d}", options=options, window=window, defect=defect
    )
