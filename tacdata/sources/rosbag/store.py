"""ROS 1 bags and ROS 2 bags as :class:`~tacdata.sources.messages.store.MessageStore`\\ s.

Read through ``rosbags`` without a ROS installation: a ROS 1 ``.bag`` file, a ROS 2 bag folder
(``metadata.yaml`` with sqlite3 ``.db3`` or ``.mcap`` storage, split bags included) or a bare
ROS 2 storage file without ``metadata.yaml``. Bags store one time per message: log time and
publish time are the same. A ROS 1 bag without its index (the recorder was killed) is refused,
or under ``truncated: recover`` read chunk by chunk up to the cut (:mod:`.linear`); so is a
ROS 2 bag its recorder did not close, read then from its storage files alone (:mod:`.salvage`).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterator
from functools import cached_property
from pathlib import Path
from typing import Any

from tacdata.errors import DecodeError, SourceError
from tacdata.sources.messages.options import TruncatedPolicy
from tacdata.sources.messages.store import RawMessage, TopicInfo
from tacdata.sources.rosbag.decoders import Ros1Decoders, Ros2Decoders
from tacdata.sources.rosbag.linear import Ros1Scan, index_missing, iter_ros1, scan_ros1
from tacdata.sources.rosbag.salvage import (
    Ros2Salvage,
    damage,
    is_unclosed_bag,
    iter_sqlite,
    message_zstd,
    salvage,
    unzstd,
    zstd_decompress,
)
from tacdata.yamldoc import one_line

__all__ = ["BagStore", "is_bag"]

ROS1_SUFFIX = ".bag"
ROS2_SUFFIXES = (".db3", ".mcap")


def is_bag(path: Path) -> bool:
    """A ROS 1 ``.bag`` file, a ROS 2 bag folder (closed or not), or a bare ROS 2 ``.db3`` file."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or is_unclosed_bag(path)
    return path.suffix in (ROS1_SUFFIX, ".db3")


class BagStore:
    """One bag.

    Args:
        path: ``.bag`` file, ROS 2 bag folder, or ROS 2 storage file (``.db3``/``.mcap``).
        truncated: What to do with a ROS 1 bag without its index (recorder interrupted).
        msg_paths: Folders of ROS message packages for the types the bag does not define.

    Raises:
        SourceError: The bag cannot be opened (missing files, bad metadata, unknown storage),
            or it is truncated under ``TruncatedPolicy.ERROR``.
    """

    def __init__(
        self,
        path: Path,
        *,
        truncated: TruncatedPolicy = TruncatedPolicy.ERROR,
        msg_paths: tuple[str, ...] = (),
    ) -> None:
        self._path = Path(path)
        self.ros_version = 1 if self._path.suffix == ROS1_SUFFIX else 2
        self._decoders: dict[int, Callable[[bytes], Any]] = {}
        self._ros1 = Ros1Decoders(msg_paths)
        self._ros2 = Ros2Decoders(msg_paths)
        self._factories: list[Ros1Decoders | Ros2Decoders] = [self._ros1, self._ros2]
        self._linear: Ros1Scan | None = None
        self._salvage: Ros2Salvage | None = None
        self.truncated = self.ros_version == 1 and index_missing(self._path)
        if self.truncated:
            self._recover(truncated)
            return
        if self.ros_version == 2 and (why := damage(self._path)):
            self.truncated = True
            self._salvage_ros2(why, truncated)
            return
        try:
            opened = self._open()
        except SourceError as exc:
            if self.ros_version == 2 and isinstance(exc.__cause__, KeyError):
                # rosbags refuses a definition encoding it does not map: rosbag2 writes
                # ``unknown`` when the recorder found no definition of a type. Its storage is
                # whole: read it directly (the type then needs msg_paths, or is standard).
                self._storage_only(f"a message definition encoded {one_line(exc.__cause__)}")
                return
            if self.ros_version != 1 or "index" not in str(exc.__cause__):
                raise
            self.truncated = True  # cut inside the index the recorder was writing as it closed
            self._recover(truncated)
            return
        with opened as reader:
            if self.ros_version == 2 and (why := _stale_counts(reader)):
                self.truncated = True
                self._salvage_ros2(why, truncated)
                return
            self._connections = [c._replace(owner=None) for c in reader.connections]
            self._start = _safe_int(lambda: reader.start_time)
            self._end = _safe_int(lambda: reader.end_time)
            self._count = _safe_int(lambda: reader.message_count)
            self._facts = _facts(reader, self.ros_version)
            self._plan = _storage_plan(reader) if self.ros_version == 2 else None

    def _recover(self, policy: TruncatedPolicy) -> None:
        """Read a ROS 1 bag without its index chunk by chunk, or refuse it."""
        if policy is TruncatedPolicy.ERROR:
            raise SourceError(
                "ROS 1 bag is truncated: its index is missing or cut short (the recorder was "
                "interrupted). Refusing a partial recording; set the source option truncated: recover "
                "to read every complete chunk before the cut, or repair it with `rosbag reindex`",
                file=self._path,
            )
        scan = self._linear = scan_ros1(self._path)
        self._connections = scan.connections
        self._start, self._end, self._count = scan.start_ns, scan.end_ns, scan.message_count
        self._facts = {"format": "rosbag1", "chunks": len(scan.chunks), "truncated": True}
        self._plan = None

    def _salvage_ros2(self, why: str, policy: TruncatedPolicy) -> None:
        """Read a ROS 2 bag its recorder did not close from its storage alone, or refuse it."""
        if policy is TruncatedPolicy.ERROR:
            raise SourceError(
                f"ROS 2 bag was not closed by its recorder: {why}. Refusing a partial recording; set "
                "truncated: recover in the schema's source.options to read every complete message "
                "before the cut (or rebuild metadata.yaml with `ros2 bag reindex`)",
                file=self._path,
            )
        self._read_storage(truncated=True, damage=why)

    def _storage_only(self, why: str) -> None:
        """Read a closed ROS 2 bag from its storage files, as :meth:`_salvage_ros2` does."""
        self._read_storage(read=f"from storage ({why})")

    def _read_storage(self, **facts: Any) -> None:
        """Take the bag's messages from its storage files alone (:func:`salvage`); ``facts`` say why."""
        scan = self._salvage = salvage(self._path, zstd=message_zstd(self._path))
        self._connections = scan.connections
        self._start, self._end, self._count = scan.start_ns, scan.end_ns, scan.message_count
        kinds = sorted({kind for kind, *_ in scan.files})
        self._facts = {"format": "rosbag2", "storage": "/".join(kinds), **facts}
        self._plan = None

    def _open(self) -> Any:
        from rosbags.rosbag1 import Reader as Reader1
        from rosbags.rosbag2 import Reader as Reader2

        try:
            reader = Reader1(self._path) if self.ros_version == 1 else Reader2(self._path)
            reader.open()
        except FileNotFoundError as exc:
            raise SourceError(f"bag is incomplete ({exc})", file=self._path) from exc
        except Exception as exc:  # rosbags raises ReaderError, KeyError, yaml and sqlite errors
            raise SourceError(
                f"cannot open ROS {self.ros_version} bag ({type(exc).__name__}: {one_line(exc)})",
                file=self._path,
            ) from exc
        return _Closing(reader)

    @property
    def path(self) -> Path:
        return self._path

    @property
    def damage(self) -> str | None:
        """What a ROS 2 bag its recorder did not close lacks (``None``: closed, or ROS 1)."""
        return self._facts.get("damage") if self._salvage is not None else None

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without cached decoders (closures); process pools send readers to workers."""
        return {**self.__dict__, "_decoders": {}}

    def topics(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        for conn in self._connections:
            prev = out.get(conn.topic)
            own = conn.msgcount if isinstance(conn.msgcount, int) else 0  # as metadata.yaml wrote it
            count = max(own, 0) + (prev.count or 0 if prev else 0)
            encoding = "ros1" if self.ros_version == 1 else conn.ext.serialization_format
            out[conn.topic] = TopicInfo(
                topic=conn.topic, msgtype=conn.msgtype, encoding=encoding, count=count
            )
        return out

    def start_ns(self) -> int:
        return self._start if self._count else 0

    def messages(
        self, topics: Collection[str] | None = None, *, window: tuple[int, int] | None = None
    ) -> Iterator[RawMessage]:
        wanted = set(topics) if topics is not None else None
        if self._linear is not None:
            ids = None if wanted is None else {c.id for c in self._connections if c.topic in wanted}
            start, stop = window if window is not None else (None, None)
            topic = {c.id: c.topic for c in self._connections}
            for conn, t, data in iter_ros1(self._path, self._linear, ids):
                if (start is None or t >= start) and (stop is None or t < stop):
                    yield RawMessage(topic[conn], conn, t, t, data)
            return
        if self._salvage is not None:
            try:
                yield from self._salvaged(wanted, window)
            except SourceError:
                raise
            except Exception as exc:  # sqlite3 and mcap errors past what the scan read
                raise SourceError(f"bag is corrupt ({type(exc).__name__}: {exc})", file=self._path) from exc
            return
        if self._plan is not None:
            try:
                yield from self.messages_direct(wanted, window)
            except SourceError:
                raise
            except Exception as exc:  # sqlite3 and rosbags errors on damaged storage files
                raise SourceError(f"bag is corrupt ({type(exc).__name__}: {exc})", file=self._path) from exc
            return
        with self._open() as reader:
            try:
                yield from self._iter(reader, wanted, window)
            except Exception as exc:  # rosbags raises ReaderError, sqlite3 errors on damaged bags
                if isinstance(exc, SourceError):
                    raise
                raise SourceError(f"bag is corrupt ({type(exc).__name__}: {exc})", file=self._path) from exc

    def messages_direct(
        self, wanted: set[str] | None, window: tuple[int, int] | None = None
    ) -> Iterator[RawMessage]:
        """ROS 2 storage files read directly: no ``metadata.yaml`` re-parse, MCAP via fast chunks."""
        kind, paths, per_message = self._plan  # type: ignore[misc]
        key = {
            (c.topic, c.msgtype): _conn_key(c)
            for c in self._connections
            if wanted is None or c.topic in wanted
        }
        if not key:
            return
        topics = {t for t, _ in key}
        for path in paths:
            if kind == "mcap":
                from tacdata.sources.mcap.store import McapStore

                store = McapStore(path)
                types = store.channel_types()
                for raw in store.messages(topics, window=window):
                    conn = key.get((raw.topic, types.get(raw.channel, "")))
                    if conn is not None:
                        data = zstd_decompress(raw.data) if per_message else raw.data
                        yield RawMessage(raw.topic, conn, raw.log_time_ns, raw.publish_time_ns, data)
                continue
            from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

            storage = Sqlite3Reader(path)
            storage.open()
            try:
                mine = [c for c in storage.connections if (c.topic, c.msgtype) in key]
                if mine:
                    start, stop = window if window is not None else (None, None)
                    for connection, t, data in storage.messages(mine, start, stop):
                        data = zstd_decompress(data) if per_message else data
                        channel = key[(connection.topic, connection.msgtype)]
                        yield RawMessage(connection.topic, channel, t, t, data)
            finally:
                storage.close()

    def _salvaged(self, wanted: set[str] | None, window: tuple[int, int] | None) -> Iterator[RawMessage]:
        """Messages of an unclosed ROS 2 bag, up to what its scan found readable."""
        scan = self._salvage
        assert scan is not None
        conns = {c.id: c for c in self._connections if wanted is None or c.topic in wanted}
        unpack = unzstd if scan.zstd else (lambda data: data)
        for kind, path, last, mapping in scan.files:
            mine = {own: conn for own, conn in mapping.items() if conn in conns}
            if not mine:
                continue
            if kind == "sqlite3":
                for conn, t, data in iter_sqlite(path, last, mine, window):
                    yield RawMessage(conns[conn].topic, conn, t, t, unpack(data))
                continue
            from tacdata.sources.mcap.store import McapStore

            store = McapStore(path, truncated=TruncatedPolicy.RECOVER)
            topics = {conns[c].topic for c in mine.values()}
            for raw in store.messages(topics, window=window):
                key = mine.get(raw.channel)
                if key is not None:
                    yield RawMessage(raw.topic, key, raw.log_time_ns, raw.publish_time_ns, unpack(raw.data))

    def _iter(
        self, reader: Any, wanted: set[str] | None, window: tuple[int, int] | None = None
    ) -> Iterator[RawMessage]:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        storages = getattr(getattr(reader, "storage", None), "storages", None)
        start, stop = window if window is not None else (None, None)
        if self.ros_version == 1 or not storages:
            for conn, t, data in reader.messages(connections=conns, start=start, stop=stop):
                yield RawMessage(conn.topic, _conn_key(conn), t, t, data)
            return
        # A ROS 2 bag folder: read each storage file directly, matching its connections to the
        # metadata.yaml ones by topic and type only. rosbags also compares QoS profiles, which
        # metadata.yaml and the storage often spell differently, and then yields nothing.
        key = {(c.topic, c.msgtype): _conn_key(c) for c in conns}
        per_message = reader.storage.metadata.compression_mode == "message"
        for storage in storages:
            mine = [c for c in storage.connections if (c.topic, c.msgtype) in key]
            if not mine:
                continue
            for conn, t, data in storage.messages(mine, start, stop):
                if per_message:
                    data = zstd_decompress(data)
                yield RawMessage(conn.topic, key[(conn.topic, conn.msgtype)], t, t, data)

    def decode(self, message: RawMessage) -> Any:
        decoder = self._decoders.get(message.channel)
        if decoder is None:
            conn = next(c for c in self._connections if _conn_key(c) == message.channel)
            try:
                decoder = next(d for f in self._factories if (d := f.decoder_for(conn)) is not None)
            except DecodeError as exc:
                raise exc.with_context(stream=message.topic, file=self._path) from exc.__cause__
            self._decoders[message.channel] = decoder
        try:
            return decoder(bytes(message.data))
        except DecodeError as exc:
            raise exc.with_context(stream=message.topic, file=self._path) from exc.__cause__

    def metadata(self) -> dict[str, Any]:
        return dict(self._facts.get("custom_data") or {})

    def files(self) -> list[Path]:
        if self._path.is_dir():
            return sorted(p for p in self._path.iterdir() if p.is_file())
        return [self._path]

    def notes(self) -> list[str]:
        scan = self._linear
        cut = (
            [f"{self._path.name}: truncated bag, {len(scan.chunks)} complete chunks read without its index"]
            if scan is not None
            else []
        )
        if self._salvage is not None and "damage" not in self._facts:
            cut = [f"{self._path.name}: read {self._facts['read']}"]
        elif self._salvage is not None:
            cut = [
                f"{self._path.name}: ROS 2 bag not closed by its recorder: {self._facts['damage']}; "
                f"{self._salvage.message_count} complete messages read from its storage"
            ]
        return (
            cut
            + [
                f"{topic}: {n} trailing bytes after each message ignored (not part of its definition)"
                for topic, n in sorted(self._ros1.trailing.items())
            ]
            + [f"{topic}: {why}" for topic, why in sorted(self._ros2.fallbacks.items())]
        )

    def describe(self) -> dict[str, Any]:
        """Format facts for ``tacdata inspect``."""
        return {k: v for k, v in self._facts.items() if k != "custom_data"} | {
            "message_count": self._count,
            "files": [p.name for p in self.files()],
        }

    @cached_property
    def duration_ns(self) -> int:
        """Time between the first and last message in nanoseconds."""
        return max(0, self._end - self._start) if self._count else 0


class _Closing:
    """Context manager closing a rosbags reader."""

    def __init__(self, reader: Any) -> None:
        self.reader = reader

    def __enter__(self) -> Any:
        return self.reader

    def __exit__(self, *exc: object) -> None:
        self.reader.close()


def _conn_key(conn: Any) -> int:
    return conn.id if isinstance(conn.id, int) else hash(conn.id)


def _safe_int(get: Callable[[], int]) -> int:
    try:
        value = int(get())
    except (ValueError, TypeError, AttributeError):
        return 0
    return value if 0 <= value < 2**63 - 1 else 0


def _facts(reader: Any, ros_version: int) -> dict[str, Any]:
    facts: dict[str, Any] = {"format": f"rosbag{ros_version}"}
    if ros_version == 1:
        chunks = list(getattr(reader, "chunks", {}).values())
        facts["chunks"] = len(chunks)
        facts["compression"] = sorted({_compression(c.decompressor) for c in chunks})
        return facts
    storage = getattr(reader, "storage", None)
    meta = getattr(storage, "metadata", None)
    inner = getattr(storage, "storages", None) or [storage]
    facts["storage"] = {"Sqlite3Reader": "sqlite3", "McapReader": "mcap"}.get(
        type(inner[0]).__name__, "unknown"
    )
    facts["ros_distro"] = getattr(meta, "ros_distro", None)
    facts["compression"] = getattr(meta, "compression_format", None)
    facts["custom_data"] = getattr(meta, "custom", None)
    return facts


def _compression(decompressor: Any) -> str:
    module = str(getattr(decompressor, "__module__", "") or "") + str(decompressor)
    return next((name for name in ("bz2", "lz4") if name in module), "none")


def _stale_counts(reader: Any) -> str | None:
    """``metadata.yaml`` counting other messages than the storage files hold (written at a split)."""
    storages = getattr(getattr(reader, "storage", None), "storages", None)
    if not storages or getattr(reader.storage.metadata, "compression_mode", None) == "file":
        return None
    try:
        stored = sum(c.msgcount for s in storages for c in s.connections)
        listed = int(reader.message_count)
    except (AttributeError, TypeError, ValueError):
        return None
    if stored == listed:
        return None
    return f"metadata.yaml is stale: it counts {listed} messages, the storage files hold {stored}"


def _storage_plan(reader: Any) -> tuple[str, list[Path], bool] | None:
    """``(storage kind, storage files, per-message zstd)`` to read a ROS 2 bag directly, if possible."""
    storage = getattr(reader, "storage", None)
    inner = getattr(storage, "storages", None)
    meta = getattr(storage, "metadata", None)
    mode = getattr(meta, "compression_mode", None)
    if inner is None:
        inner, mode = [storage], None  # a bare storage file
    if mode == "file" or not inner:
        return None
    kinds = {type(x).__name__ for x in inner}
    if kinds == {"McapReader"}:
        kind = "mcap"
    elif kinds == {"Sqlite3Reader"}:
        kind = "sqlite3"
    else:
        return None
    return kind, [Path(x.path) for x in inner], mode == "message"
