"""One episode of a message-based recording, behind :class:`~tacdata.sources.base.EpisodeReader`.

Streams are named by topic. An episode is a whole file/bag or a log-time window of one
(see :mod:`tacdata.sources.messages.markers`). Each stream's clock is its time source
(:class:`~tacdata.sources.messages.options.TimeSource`): header stamp by default.

Ordering: table rows are sorted by time when messages arrive out of order (a documented
recovery, counted in :meth:`MessageEpisode.notes`); video frames must not go back in time,
since a packet stream cannot be reordered without breaking its decode.

A truncated recording read under ``truncated: recover`` is cut at its last complete control
tick once a rig schema is known (:meth:`MessageEpisode.recover_for`,
:mod:`tacdata.sources.messages.recover`): every stream then ends at that tick.
"""

from __future__ import annotations

import json
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tacdata.errors import DecodeError, SourceError, TacdataError
from tacdata.sources.base import Frame, StreamInfo, Table
from tacdata.sources.messages.fields import as_bytes, get, stamp_ns
from tacdata.sources.messages.images import compressed_to_rgb, raw_to_rgb
from tacdata.sources.messages.options import SourceOptions, TimeSource
from tacdata.sources.messages.stamps import stamp_reader
from tacdata.sources.messages.store import MessageStore, RawMessage, TopicInfo
from tacdata.sources.messages.tables import TableBuilder, select_field
from tacdata.sources.messages.types import SUPPORTED, MessageKind, message_kind, stream_kind
from tacdata.sources.messages.video import REMUXABLE, Packet, PacketDecoder, codec_of, is_keyframe
from tacdata.sources.presence import nearest_names
from tacdata.video.scale import ScaleTo, resize_image

if TYPE_CHECKING:
    from tacdata.schema.model import RigSchema

__all__ = ["OPEN_END", "MessageEpisode"]

#: End of the log-time window of an episode that runs to the end of its recording.
OPEN_END = 2**63 - 1


class MessageEpisode:
    """One episode read from a :class:`MessageStore`.

    Args:
        store: The recording.
        episode_id: Stable identifier (path of the file without suffix, plus ``/episode_NNNN``
            when a recording is split at markers).
        options: Time sources, metadata and task topics.
        window: ``(start_ns, stop_ns)`` log-time window of the episode, or ``None`` for all.
        defect: When set, the episode is unusable (e.g. started but never stopped) and every
            read raises :class:`SourceError` with this text.
    """

    def __init__(
        self,
        store: MessageStore,
        *,
        episode_id: str,
        options: SourceOptions | None = None,
        window: tuple[int, int] | None = None,
        defect: str | None = None,
    ) -> None:
        self._store = store
        self._id = episode_id
        self._options = options or SourceOptions()
        self._window = window
        self._defect = defect
        self._notes: list[str] = []
        self._prefetched: dict[str, Any] | None = None
        self._recover: RigSchema | None = None
        self._keep: dict[str, int] | None = None  # per topic, rows or frames kept (recovery)
        self._recovery: str | None = None

    @property
    def episode_id(self) -> str:
        return self._id

    @property
    def root(self) -> Path:
        return self._store.path

    @property
    def window(self) -> tuple[int, int] | None:
        """Log-time window ``(start_ns, stop_ns)`` of the episode within its recording."""
        return self._window

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the prefetched tables and times (rebuilt on first read)."""
        return {**self.__dict__, "_prefetched": None}

    def __repr__(self) -> str:
        return f"MessageEpisode({self._store.path}, {self._id!r})"

    def notes(self) -> list[str]:
        """Recoveries applied while reading this episode (store-level ones included)."""
        return list(dict.fromkeys([*self._store.notes(), *self._notes]))

    def place_under(self, folder: str) -> None:
        """Prefix the episode id with ``folder`` (its recording's folder within the session)."""
        self._id = f"{folder}/{self._id}"

    @property
    def truncated(self) -> bool:
        """Whether the recording was cut short (and is read up to the cut)."""
        return bool(getattr(self._store, "truncated", False))

    def recover_for(self, schema: RigSchema) -> None:
        """Cut every stream of a truncated recording at the last control tick of ``schema``
        that every required stream reaches (found on the first read, one pass)."""
        if self.truncated and (self._window is None or self._window[1] == OPEN_END):
            self._recover = schema  # the episode the cut went through (not one stopped before it)

    def recovery(self) -> str | None:
        """What recovering the truncated recording cut (one line), ``None`` when not recovered."""
        self._cap("")
        return self._recovery

    def _cap(self, topic: str) -> int | None:
        """Rows or frames of ``topic`` kept after a recovery cut, ``None``: all."""
        if self._recover is not None and self._keep is None:
            from tacdata.sources.messages.recover import complete_ticks

            whole = MessageEpisode(
                self._store, episode_id=self._id, options=self._options, window=self._window
            )
            recovery = complete_ticks(whole, self._recover)
            damage = getattr(self._store, "damage", None)  # what the store found wrong, if it says
            self._keep = recovery.keep
            self._recovery = recovery.note + (f" (the recording: {damage})" if damage else "")
            self._prefetched, self._notes = whole._prefetched, whole._notes
        return None if self._keep is None else self._keep.get(topic)

    # -- streams ---------------------------------------------------------------------------

    def _check(self) -> None:
        if self._defect is not None:
            raise SourceError(self._defect, episode=self._id, file=self._store.path)

    def streams(self) -> list[StreamInfo]:
        self._check()
        out = []
        for topic, info in self._store.topics().items():
            kind = self._kind(topic, info)
            skind = stream_kind(topic, kind) if kind is not None else None
            if skind is None:
                continue
            codec = "rawvideo" if kind is MessageKind.IMAGE else None
            frames = info.count if self._window is None else None
            cap = self._cap(topic)
            if cap is not None and frames is not None:
                frames = min(frames, cap)
            out.append(StreamInfo(name=topic, kind=skind, path=self._store.path, frames=frames, codec=codec))
        return out

    def stream(self, name: str) -> StreamInfo:
        """Look a stream up by topic; the error lists the topics that are streams."""
        for info in self.streams():
            if info.name == name:
                return info
        self._topic(name)  # raises the precise error (missing or unsupported type)
        raise SourceError(f"topic {name!r} is not a stream", episode=self._id, stream=name)

    def _kind(self, topic: str, info: TopicInfo) -> MessageKind | None:
        """What ``topic`` carries: its type's kind, or its numbers when it is read as a table."""
        return message_kind(info.msgtype, as_table=topic in self._options.numeric_topics)

    def _topic(self, name: str) -> tuple[TopicInfo, MessageKind]:
        self._check()
        topics = self._store.topics()
        info = topics.get(name)
        if info is None:
            raise SourceError(
                f"missing topic {name!r}; nearest topics present: {nearest_names(name, topics)}",
                episode=self._id,
                stream=name,
                file=self._store.path,
            )
        kind = self._kind(name, info)
        if kind is None:
            raise SourceError(
                f"topic {name!r} has message type {info.msgtype!r}, which tacdata cannot read as a "
                f"stream (supported: {SUPPORTED})",
                episode=self._id,
                stream=name,
                file=self._store.path,
            )
        return info, kind

    def video_info(self, name: str) -> StreamInfo:
        """Stream info with codec and frame size, from the first frame (decodes one frame)."""
        info, kind = self._topic(name)
        if not kind.is_video:
            raise SourceError(
                f"topic {name!r} ({info.msgtype}) is not a video stream",
                episode=self._id,
                stream=name,
                file=self._store.path,
            )
        base = self.stream(name)
        codec = base.codec
        if kind is MessageKind.COMPRESSED_VIDEO:
            for _, msg, _ in self._decoded(name):
                codec = codec_of(str(get(msg, "format", "")))
                break
        frame = next(iter(self.iter_frames(name)), None)
        h, w = frame.image.shape[:2] if frame is not None else (None, None)
        return StreamInfo(
            name=name, kind=base.kind, path=base.path, frames=base.frames, codec=codec, width=w, height=h
        )

    # -- metadata --------------------------------------------------------------------------

    def metadata(self) -> dict[str, Any]:
        self._check()
        meta = dict(self._store.metadata())
        topics = self._store.topics()
        mtopic = self._options.metadata_topic
        if mtopic and mtopic in topics and message_kind(topics[mtopic].msgtype) is MessageKind.TEXT:
            for _raw, msg, _ in self._decoded(mtopic, time_source=TimeSource.LOG):
                try:
                    data = json.loads(str(get(msg, "data", "")))
                except json.JSONDecodeError as exc:
                    raise SourceError(
                        f"metadata message is not JSON ({exc})",
                        episode=self._id,
                        stream=mtopic,
                        file=self._store.path,
                    ) from exc
                if isinstance(data, dict):
                    meta.update(data)
        ttopic = self._options.task_topic
        if ttopic:
            info, kind = self._topic(ttopic)
            if kind is not MessageKind.TEXT:
                raise SourceError(
                    f"task topic must be std_msgs/String, found {info.msgtype}",
                    episode=self._id,
                    stream=ttopic,
                    file=self._store.path,
                )
            texts = [
                str(get(msg, "data", "")) for _, msg, _ in self._decoded(ttopic, time_source=TimeSource.LOG)
            ]
            if texts:
                meta["task"] = meta["language_instruction"] = texts[-1]
        return meta

    # -- reading ---------------------------------------------------------------------------

    def _raw(self, topic: str) -> Iterator[RawMessage]:
        window = self._window
        for raw in self._store.messages([topic], window=window):
            if window is None or window[0] <= raw.log_time_ns < window[1]:
                yield raw

    def _start_ns(self) -> int:
        return self._window[0] if self._window is not None else self._store.start_ns()

    def _context(self, topic: str) -> dict[str, Any]:
        return {"episode": self._id, "stream": topic, "file": self._store.path}

    def _time_s(self, time_ns: int | None) -> float | None:
        return (time_ns - self._start_ns()) / 1e9 if time_ns is not None else None

    def _decoded(
        self, topic: str, *, time_source: TimeSource | None = None
    ) -> Iterator[tuple[RawMessage, Any, int]]:
        """``(raw, decoded, time_ns)`` for every message of ``topic`` in the episode."""
        source = time_source or self._options.time_source_of(topic)
        for raw in self._raw(topic):
            msg = self._decode(raw)
            yield raw, msg, _pick_time(raw, msg, source)

    def read_table(self, name: str, *, field: str | None = None) -> Table:
        """Read a numeric topic whole; ``field`` keeps one message field (``position``: joint names)."""
        info, kind = self._topic(name)
        if not kind.is_table:
            raise SourceError(
                f"topic {name!r} ({info.msgtype}) is not numeric; "
                + (
                    "use it as episode_marker or task_topic"
                    if kind is MessageKind.TEXT
                    else "it is a video stream"
                ),
                **self._context(name),
            )
        builder = self._prefetched_part(name, "builders")
        if not len(builder):
            raise SourceError("topic has no messages in this episode", **self._context(name))
        table: Table
        table, backwards = builder.build(name, self._store.path)
        if backwards:
            self._notes.append(f"{name}: {backwards} rows out of time order, sorted by time")
        cap = self._cap(name)
        if cap is not None and cap < len(table):
            table = _head(table, cap)
        if field is not None:
            try:
                return select_field(table, field)
            except DecodeError as exc:
                raise exc.with_context(**self._context(name)) from exc.__cause__
        return table

    def frame_times_ns(self, name: str) -> np.ndarray:
        self._video(name)
        times = self._prefetched_part(name, "times")
        out = np.asarray(times[: self._cap(name)], dtype=np.int64)
        back = np.flatnonzero(np.diff(out) < 0)
        if back.size:
            self._backwards(name, int(back[0]) + 1, int(out[back[0] + 1]), int(out[back[0]]))
        return out

    def _prefetch(self) -> dict[str, Any]:
        """One pass over the recording: every table's rows and every video topic's frame times.

        Ingest reads every table and every camera's times before decoding frames; one pass
        instead of one per topic. A decode error is kept with its topic and raised when that
        topic is read, so one bad topic does not block the others.
        """
        if self._prefetched is not None:
            return self._prefetched
        builders: dict[str, TableBuilder] = {}
        times: dict[str, list[int]] = {}
        fast: dict[str, Any] = {}
        for topic, info in self._store.topics().items():
            kind = self._kind(topic, info)
            if kind is not None and kind.is_table:
                builders[topic] = TableBuilder(kind, info.msgtype)
            elif kind is not None and kind.is_video:
                times[topic] = []
                fast[topic] = stamp_reader(info.encoding, info.msgtype)
        errors: dict[str, TacdataError] = {}
        for raw in self._raw_many({*builders, *times}):
            topic = raw.topic
            if topic in errors:
                continue
            try:
                if topic in times:
                    times[topic].append(self._time(raw, fast[topic]))
                else:
                    msg = self._decode(raw)
                    t = _pick_time(raw, msg, self._options.time_source_of(topic))
                    try:
                        builders[topic].add(msg, t)
                    except DecodeError as exc:
                        raise exc.with_context(
                            time_s=self._time_s(t), **self._context(topic)
                        ) from exc.__cause__
            except DecodeError as exc:
                errors[topic] = exc
        self._prefetched = {"builders": builders, "times": times, "errors": errors}
        return self._prefetched

    def _prefetched_part(self, name: str, part: str) -> Any:
        cache = self._prefetch()
        if name in cache["errors"]:
            raise cache["errors"][name]
        return cache[part][name]

    def _raw_many(self, topics: set[str]) -> Iterator[RawMessage]:
        window = self._window
        for raw in self._store.messages(topics, window=window):
            if window is None or window[0] <= raw.log_time_ns < window[1]:
                yield raw

    def _decode(self, raw: RawMessage) -> Any:
        try:
            return self._store.decode(raw)
        except DecodeError as exc:
            raise exc.with_context(
                time_s=self._time_s(raw.log_time_ns), **self._context(raw.topic)
            ) from exc.__cause__

    def _time(self, raw: RawMessage, fast: Any) -> int:
        """A message's time per its topic's time source, from its bytes when the layout allows."""
        source = self._options.time_source_of(raw.topic)
        if source is TimeSource.LOG:
            return raw.log_time_ns
        if source is TimeSource.PUBLISH:
            return raw.publish_time_ns
        stamp: int | None = fast(raw.data) if fast is not None else None
        if stamp is not None:
            return stamp
        return _pick_time(raw, self._decode(raw), source)

    def _video(self, name: str) -> tuple[TopicInfo, MessageKind]:
        info, kind = self._topic(name)
        if not kind.is_video:
            raise SourceError(f"topic {name!r} ({info.msgtype}) is not a video stream", **self._context(name))
        return info, kind

    def _backwards(self, name: str, index: int, t: int, prev: int) -> None:
        raise SourceError(
            f"frame {index} is stamped {(prev - t) / 1e6:.3f} ms before frame {index - 1}: messages out of "
            "time order (video frames cannot be reordered); check the recorder's clock or choose another "
            "time_source (header, log, publish)",
            time_s=self._time_s(t),
            **self._context(name),
        )

    def iter_frames(self, name: str, *, threads: bool = True, size: ScaleTo | None = None) -> Iterator[Frame]:
        """Decode a video topic; ``threads=False`` keeps a packet decoder on one core.

        ``size`` (``(width, height)``) scales every frame to that size as it is decoded.
        """
        frames = self._frames(name, threads=threads, size=size)
        cap = self._cap(name)
        try:
            for frame in frames:
                if cap is not None and frame.index >= cap:
                    return
                yield frame
        finally:
            frames.close()

    def _frames(self, name: str, *, threads: bool, size: ScaleTo | None) -> Generator[Frame, None, None]:
        _, kind = self._video(name)
        if kind is MessageKind.COMPRESSED_VIDEO:
            yield from self._iter_video_frames(name, threads=threads, size=size)
            return
        depth_max = self._options.depth_max.get(name)

        def convert(msg: Any) -> np.ndarray:
            if kind is MessageKind.IMAGE:
                return raw_to_rgb(msg, depth_max=depth_max)
            return compressed_to_rgb(msg, depth_max=depth_max)

        prev: int | None = None
        for index, (_, msg, t) in enumerate(self._decoded(name)):
            if prev is not None and t < prev:
                self._backwards(name, index, t, prev)
            prev = t
            try:
                image = convert(msg)
            except DecodeError as exc:
                raise DecodeError(
                    f"frame {index}: {exc.message}", time_s=self._time_s(t), **self._context(name)
                ) from exc
            if size is not None:
                image = resize_image(image, size)
            yield Frame(index=index, time_ns=t, image=image, keyframe=True)

    def _iter_video_frames(self, name: str, *, threads: bool, size: ScaleTo | None) -> Iterator[Frame]:
        times: list[int] = []
        decoder: PacketDecoder | None = None
        for _raw, msg, t in self._decoded(name):
            codec = self._codec(name, msg, t)
            if decoder is None:
                decoder = PacketDecoder(
                    codec,
                    threads=threads,
                    context=self._context(name),
                    time_of=lambda i: (times[i] - self._start_ns()) if i < len(times) else None,
                    size=size,
                )
            elif codec != decoder.codec:
                raise DecodeError(
                    f"video format changes from {decoder.codec} to {codec}",
                    time_s=self._time_s(t),
                    **self._context(name),
                )
            if times and t < times[-1]:
                self._backwards(name, len(times), t, times[-1])
            times.append(t)
            for index, image, key in decoder.decode(as_bytes(get(msg, "data", b""))):
                yield Frame(index=index, time_ns=times[index], image=image, keyframe=key)
        if decoder is not None:
            for index, image, key in decoder.flush():
                yield Frame(index=index, time_ns=times[index], image=image, keyframe=key)

    def _codec(self, name: str, msg: Any, t: int) -> str:
        try:
            return codec_of(str(get(msg, "format", "")))
        except DecodeError as exc:
            raise exc.with_context(time_s=self._time_s(t), **self._context(name)) from exc.__cause__

    def iter_packets(self, name: str) -> Iterator[Packet]:
        """Compressed video packets as recorded (for remuxing without re-encoding).

        Raises:
            SourceError: The topic is not a compressed video stream, or its codec is not H.264/H.265.
        """
        info, kind = self._video(name)
        if kind is not MessageKind.COMPRESSED_VIDEO:
            raise SourceError(
                f"topic {name!r} ({info.msgtype}) carries images, not video packets; it must be re-encoded",
                **self._context(name),
            )
        prev: int | None = None
        cap = self._cap(name)
        for index, (_, msg, t) in enumerate(self._decoded(name)):
            if cap is not None and index >= cap:
                return
            codec = self._codec(name, msg, t)
            if codec not in REMUXABLE:
                raise SourceError(
                    f"{codec} packets cannot be remuxed (only {', '.join(REMUXABLE)})", **self._context(name)
                )
            if prev is not None and t < prev:
                self._backwards(name, index, t, prev)
            prev = t
            data = bytes(as_bytes(get(msg, "data", b"")))
            yield Packet(index=index, time_ns=t, data=data, keyframe=is_keyframe(data, codec), codec=codec)

    def source_files(self) -> list[Path]:
        return self._store.files()


def _head(table: Table, rows: int) -> Table:
    """The first ``rows`` rows of ``table``."""
    time_ns = table.time_ns[:rows] if table.time_ns is not None else None
    columns = {k: v[:rows] for k, v in table.columns.items()}
    return Table(name=table.name, path=table.path, columns=columns, time_ns=time_ns, units=table.units)


def _pick_time(raw: RawMessage, msg: Any, source: TimeSource) -> int:
    if source is TimeSource.LOG:
        return raw.log_time_ns
    if source is TimeSource.PUBLISH:
        return raw.publish_time_ns
    stamp = stamp_ns(msg)
    return stamp if stamp is not None else raw.log_time_ns
