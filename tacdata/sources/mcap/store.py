"""An MCAP file as a :class:`~tacdata.sources.messages.store.MessageStore`.

Reading uses the summary section (chunk indexes) when it is complete and falls back to a
linear, non-indexed read of every record when it is missing or unusable (e.g. a summary that
indexes chunks but does not repeat the channel records, on which ``mcap``'s indexed reader
raises ``KeyError``). A file without its footer (recorder killed) is refused unless the
``truncated: recover`` option asks to read every complete record before the cut.
"""

from __future__ import annotations

import contextlib
import io
import struct
from collections.abc import Callable, Collection, Iterator
from functools import cached_property
from pathlib import Path
from typing import IO, Any, cast

from tacdata.errors import DecodeError, SourceError
from tacdata.sources.messages.options import TruncatedPolicy
from tacdata.sources.messages.store import RawMessage, TopicInfo

__all__ = ["MAGIC", "McapStore"]

MAGIC = b"\x89MCAP0\r\n"
#: Decoders built by the default factories, shared across files with the same schema: building
#: one (parsing a ROS 2 definition, a protobuf descriptor set) costs more than many decodes.
_SHARED_DECODERS: dict[tuple[str, str, str, bytes], Callable[[bytes], Any]] = {}


class McapStore:
    """One MCAP file.

    Args:
        path: The ``.mcap`` file.
        truncated: What to do when the file has no footer.
        decoder_factories: Factories to decode channels (default: ROS 2, protobuf, JSON, ROS 1).

    Raises:
        SourceError: Not an MCAP file, or truncated under ``TruncatedPolicy.ERROR``.
    """

    def __init__(
        self,
        path: Path,
        *,
        truncated: TruncatedPolicy = TruncatedPolicy.ERROR,
        decoder_factories: list[Any] | None = None,
    ) -> None:
        self._path = Path(path)
        self._policy = truncated
        self._factories = decoder_factories
        self._decoders: dict[int, Callable[[bytes], Any]] = {}
        self._notes: list[str] = []
        try:
            size = self._path.stat().st_size
            with self._path.open("rb") as f:
                head = f.read(len(MAGIC))
                f.seek(max(0, size - len(MAGIC)))
                tail = f.read(len(MAGIC))
        except OSError as exc:
            raise SourceError(f"cannot read MCAP file ({exc})", file=self._path) from exc
        if size == 0:
            raise SourceError(
                "MCAP file is empty (0 bytes: the recorder wrote nothing); remove it or record it again",
                file=self._path,
            )
        if head != MAGIC:
            raise SourceError(
                f"not an MCAP file (starts with {head[:8]!r}, expected the MCAP magic)", file=self._path
            )
        self.size = size
        self.truncated = size < 2 * len(MAGIC) or tail != MAGIC
        if self.truncated:
            if truncated is TruncatedPolicy.ERROR:
                raise SourceError(
                    f"MCAP file is truncated: its {size} bytes do not end with the footer and magic "
                    "(the recorder was interrupted). Refusing a partial recording; set the source "
                    "option truncated: recover to read every complete record before the cut, or "
                    "repair it with `mcap recover`",
                    file=self._path,
                )
            self._notes.append(f"{self._path.name}: truncated file, read without its summary up to the cut")

    @property
    def path(self) -> Path:
        return self._path

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without decoders and caches (process pools send readers to workers)."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("summary", "_scan")}
        state["_decoders"] = {}
        if state["_factories"] is not None:
            state["_factories"] = None  # factories hold generated classes; rebuilt on use
        return state

    # -- index -----------------------------------------------------------------------------

    @cached_property
    def summary(self) -> Any | None:
        """The summary section when it is complete enough for indexed reads, else ``None``."""
        if self.truncated:
            return None
        from mcap.reader import SeekingReader

        try:
            with self._path.open("rb") as f:
                summary = SeekingReader(f).get_summary()
        except Exception as exc:  # mcap raises McapError, KeyError, struct.error on bad summaries
            self._notes.append(
                f"{self._path.name}: summary unreadable ({type(exc).__name__}: {exc}); linear read"
            )
            return None
        if summary is None:
            return None
        if _summary_usable(summary):
            return summary
        self._notes.append(f"{self._path.name}: summary does not list every channel and schema; linear read")
        return None

    @cached_property
    def _scan(self) -> dict[str, Any]:
        """Channels, schemas, counts, metadata and first log time from one linear read."""
        from mcap.records import Channel, Message, Metadata, Schema

        channels: dict[int, Any] = {}
        schemas: dict[int, Any] = {}
        counts: dict[int, int] = {}
        metadata: dict[str, str] = {}
        start: int | None = None
        with self._path.open("rb") as f:
            for record in self._records(f):
                if isinstance(record, Message):
                    counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                    start = record.log_time if start is None else min(start, record.log_time)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Metadata):
                    metadata.update(record.metadata)
        return {
            "channels": channels,
            "schemas": schemas,
            "counts": counts,
            "metadata": metadata,
            "start": start,
        }

    def _records(self, f: IO[bytes]) -> Iterator[Any]:
        from mcap.exceptions import McapError
        from mcap.stream_reader import StreamReader

        reader = StreamReader(f, skip_magic=False, validate_crcs=True)
        n = 0
        try:
            for record in reader.records:
                n += 1
                yield record
        except (McapError, struct.error, ValueError, EOFError, OSError, RuntimeError) as exc:
            if self.truncated and self._policy is TruncatedPolicy.RECOVER:
                return
            where = "truncated" if self.truncated else "corrupt"
            raise SourceError(
                f"MCAP file is {where} after {n} records ({type(exc).__name__}: {exc}); "
                "the recording is damaged — repair it with `mcap recover`",
                file=self._path,
            ) from exc

    def _channels(self) -> tuple[dict[int, Any], dict[int, Any]]:
        summary = self.summary
        if summary is not None:
            return summary.channels, summary.schemas
        return self._scan["channels"], self._scan["schemas"]

    def _counts(self) -> dict[int, int]:
        summary = self.summary
        counts: dict[int, int]
        if summary is not None and summary.statistics is not None:
            counts = dict(summary.statistics.channel_message_counts)
        else:
            counts = self._scan["counts"]
        return counts

    def topics(self) -> dict[str, TopicInfo]:
        channels, schemas = self._channels()
        counts = self._counts()
        out: dict[str, TopicInfo] = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            name = schema.name if schema is not None else ""
            prev = out.get(ch.topic)
            count = counts.get(cid, 0)
            if prev is not None:
                if prev.msgtype != name:
                    self._notes.append(
                        f"{ch.topic}: several message types ({prev.msgtype}, {name}); first kept"
                    )
                count += prev.count or 0
                name = prev.msgtype
            out[ch.topic] = TopicInfo(topic=ch.topic, msgtype=name, encoding=ch.message_encoding, count=count)
        return out

    def channel_types(self) -> dict[int, str]:
        """Channel id to schema (message type) name."""
        channels, schemas = self._channels()
        return {
            cid: (schemas[ch.schema_id].name if ch.schema_id in schemas else "")
            for cid, ch in channels.items()
        }

    def start_ns(self) -> int:
        summary = self.summary
        if summary is not None and summary.statistics is not None and summary.statistics.message_count:
            return int(summary.statistics.message_start_time)
        return int(self._scan["start"] or 0)

    def metadata(self) -> dict[str, Any]:
        if self.summary is not None and not self.summary.metadata_indexes:
            return {}
        if self.summary is not None:
            from mcap.reader import SeekingReader

            out: dict[str, Any] = {}
            with self._path.open("rb") as f:
                for record in SeekingReader(f).iter_metadata():
                    out.update(record.metadata)
            return out
        return dict(self._scan["metadata"])

    def files(self) -> list[Path]:
        return [self._path]

    def notes(self) -> list[str]:
        return list(dict.fromkeys(self._notes))

    def describe(self) -> dict[str, Any]:
        """Format facts for ``tacdata inspect``: profile, library, chunking, how it was read."""
        from mcap.reader import SeekingReader

        facts: dict[str, Any] = {"format": "mcap", "size_bytes": self.size, "truncated": self.truncated}
        try:
            with self._path.open("rb") as f:
                header = SeekingReader(f).get_header()
            facts["profile"], facts["library"] = header.profile, header.library
        except Exception as exc:  # a damaged header is reported, not fatal, for inspection
            facts["header_error"] = str(exc)
        summary = self.summary
        facts["indexed"] = summary is not None
        if summary is not None:
            facts["chunks"] = len(summary.chunk_indexes)
            facts["compression"] = sorted({c.compression or "none" for c in summary.chunk_indexes})
        return facts

    # -- messages --------------------------------------------------------------------------

    def messages(
        self, topics: Collection[str] | None = None, *, window: tuple[int, int] | None = None
    ) -> Iterator[RawMessage]:
        wanted = set(topics) if topics is not None else None
        summary = self.summary
        with self._path.open("rb") as f:
            if summary is not None and summary.chunk_indexes:
                source = self._indexed(f, wanted, window)
            else:
                source = self._linear(f, wanted)
            for raw in source:
                if window is None or window[0] <= raw.log_time_ns < window[1]:
                    yield raw

    def _indexed(
        self, f: IO[bytes], wanted: set[str] | None, window: tuple[int, int] | None
    ) -> Iterator[RawMessage]:
        from tacdata.sources.mcap.chunks import indexed_messages

        summary = self.summary
        assert summary is not None  # the indexed path is taken only for files with a summary
        channels = summary.channels
        ids = None if wanted is None else {cid for cid, ch in channels.items() if ch.topic in wanted}
        if ids is not None and not ids:
            return
        chunks = indexed_messages(f, self.summary, ids, path=self._path, window=window)
        for cid, log_time, publish_time, data in chunks:
            yield RawMessage(channels[cid].topic, cid, log_time, publish_time, data)

    def _linear(self, f: IO[bytes], wanted: set[str] | None) -> Iterator[RawMessage]:
        from mcap.records import Channel, Message

        channels: dict[int, Any] = {}
        for record in self._records(f):
            if isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise SourceError(
                        f"message on channel {record.channel_id} comes before its channel record",
                        file=self._path,
                    )
                if wanted is None or channel.topic in wanted:
                    yield RawMessage(
                        channel.topic, record.channel_id, record.log_time, record.publish_time, record.data
                    )
            elif isinstance(record, Channel):
                channels[record.id] = record

    # -- decoding --------------------------------------------------------------------------

    def decode(self, message: RawMessage) -> Any:
        decoder = self._decoders.get(message.channel)
        if decoder is None:
            decoder = self._decoder_for(message.channel)
            self._decoders[message.channel] = decoder
        try:
            # the decoders read any buffer (payloads are memoryviews of the chunk), typed as bytes
            return decoder(cast(bytes, message.data))
        except Exception as exc:  # decoders raise struct.error, protobuf DecodeError, JSON errors, ...
            raise DecodeError(
                f"cannot decode message ({type(exc).__name__}: {exc})", stream=message.topic, file=self._path
            ) from exc

    def _decoder_for(self, channel_id: int) -> Callable[[bytes], Any]:
        channels, schemas = self._channels()
        channel = channels[channel_id]
        schema = schemas.get(channel.schema_id)
        key = (channel.message_encoding, schema.name, schema.encoding, schema.data) if schema else None
        if key is not None and self._factories is None and key in _SHARED_DECODERS:
            return _SHARED_DECODERS[key]
        decoder = self._new_decoder(channel, schema)
        if key is not None and self._factories is None:
            _SHARED_DECODERS[key] = decoder
        return decoder

    def _new_decoder(self, channel: Any, schema: Any) -> Callable[[bytes], Any]:
        factories = self._factories
        if factories is None:
            from tacdata.sources.mcap.decoders import default_factories

            factories = default_factories()
        for factory in factories:
            printed = io.StringIO()
            try:
                # mcap_ros2's vendored parser prints "Error with: ..." to stderr before raising
                with contextlib.redirect_stderr(printed), contextlib.redirect_stdout(printed):
                    decoder = factory.decoder_for(channel.message_encoding, schema)
            except Exception as exc:  # a factory that accepts but cannot parse the schema
                raise DecodeError(
                    f"cannot build a decoder for {schema.name if schema else 'schemaless'} "
                    f"({channel.message_encoding}): {_parse_problem(exc, printed.getvalue(), schema)}",
                    stream=channel.topic,
                    file=self._path,
                ) from exc
            if decoder is not None:
                return decoder
        raise DecodeError(
            f"no decoder for message encoding {channel.message_encoding!r} "
            f"(schema {schema.name if schema else 'none'!r}, encoding "
            f"{schema.encoding if schema else 'none'!r}); tacdata reads cdr/ros2msg, protobuf, json and ros1",
            stream=channel.topic,
            file=self._path,
        )


def _summary_usable(summary: Any) -> bool:
    """Whether every chunk-indexed channel and every channel's schema is in the summary."""
    channels, schemas = summary.channels, summary.schemas
    for index in summary.chunk_indexes:
        if any(cid not in channels for cid in index.message_index_offsets):
            return False
    if summary.statistics is not None and summary.statistics.channel_count > len(channels):
        return False
    stats = summary.statistics
    if not channels and not (stats is not None and stats.channel_count == 0):
        return False  # channels not repeated in the summary: only a linear read finds them
    return all(ch.schema_id == 0 or ch.schema_id in schemas for ch in channels.values())


def _parse_problem(exc: Exception, printed: str, schema: Any) -> str:
    """A sentence about why a schema did not parse (the parsers' own text can be just ``---``)."""
    text = str(exc).strip()
    line = printed.strip().splitlines()[-1] if printed.strip() else ""
    if line.startswith("Error with:"):
        text = f"line {line.split(None, 4)[-1]!r} is not a field" if len(line.split()) > 4 else text
    elif len(text) < 8:
        text = f"{type(exc).__name__}: {text!r}" if text else type(exc).__name__
    definition = bytes(schema.data).decode("utf-8", "replace") if schema is not None else ""
    lines = [ln.strip() for ln in definition.splitlines()]
    if "---" in lines and "/msg/" not in (schema.name if schema is not None else ""):
        text += (
            "; the embedded definition is a service or action (request --- response), not the "
            "message the topic carries, so these messages cannot be decoded"
        )
    encoding = schema.encoding if schema is not None else "no"
    return f"its {encoding} definition does not parse ({text})"
