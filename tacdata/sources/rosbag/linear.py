"""A ROS 1 bag read chunk by chunk, without its index: what a killed recorder leaves.

``rosbag record`` writes the index (connection and chunk-info records) when it closes the
bag; a bag cut short has none (``index_pos`` 0 or past the end), so rosbags refuses it. Every
chunk is self-contained, though: it holds the connection records of its topics before their
first message. :func:`scan_ros1` walks the complete chunks from the start and stops at the
first record the cut damaged; :func:`iter_ros1` reads their messages in file order.
Record layout: ROS bag format 2.0 (``wiki.ros.org/Bags/Format/2.0``), parsed with rosbags'
own record reader.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

__all__ = ["Ros1Scan", "index_missing", "iter_ros1", "scan_ros1"]


@dataclass
class Ros1Scan:
    """The complete chunks of a bag: their connections, message counts and time range.

    Attributes:
        connections: rosbags ``Connection`` records, message counts filled in.
        chunks: ``(data offset, data size, compression)`` of each complete chunk.
        start_ns: First message time (0 when none).
        end_ns: Last message time (0 when none).
        size: Bytes of the file.
        read: Bytes up to the end of the last complete record.
    """

    connections: list[Any] = field(default_factory=list)
    chunks: list[tuple[int, int, str]] = field(default_factory=list)
    start_ns: int = 0
    end_ns: int = 0
    size: int = 0
    read: int = 0

    @property
    def message_count(self) -> int:
        return sum(c.msgcount for c in self.connections)


def index_missing(path: Path) -> bool:
    """Whether ``path`` starts as a ROS 1 bag but its index is absent (``index_pos`` 0 or past the end)."""
    from rosbags.rosbag1.reader import Header, ReaderError, RecordType

    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            if f.readline() != b"#ROSBAG V2.0\n":
                return False
            header = Header.read(f, RecordType.BAGHEADER)
            index_pos = header.get_uint64("index_pos")
            chunks, connections = header.get_uint32("chunk_count"), header.get_uint32("conn_count")
    except (OSError, ReaderError):
        return False
    if index_pos == size:  # an index of nothing ends the file: a bag recorded without messages
        return bool(chunks or connections)
    return index_pos == 0 or index_pos > size


def scan_ros1(path: Path) -> Ros1Scan:
    """Connections, counts and the complete chunks of a bag, read from its start."""

    scan = Ros1Scan(size=path.stat().st_size)
    conns: dict[int, Any] = {}
    counts: dict[int, int] = {}
    times: list[int] = []
    with path.open("rb") as f:
        for datapos, size, compression in _chunks(f, scan):
            try:
                records = list(_records(_chunk_data(f, datapos, size, compression)))
            except Exception:  # rosbags ReaderError, lz4/bz2 errors: the cut damaged this chunk
                break
            for op, header, data in records:
                if op == _CONNECTION:
                    conns.setdefault(header.get_uint32("conn"), _connection(header, data))
                elif op == _MSGDATA:
                    conn = header.get_uint32("conn")
                    counts[conn] = counts.get(conn, 0) + 1
                    times.append(header.get_time("time"))
            scan.chunks.append((datapos, size, compression))
    scan.connections = [c._replace(msgcount=counts.get(c.id, 0)) for _, c in sorted(conns.items())]
    if times:
        scan.start_ns, scan.end_ns = min(times), max(times)
    return scan


def iter_ros1(path: Path, scan: Ros1Scan, wanted: set[int] | None) -> Iterator[tuple[int, int, bytes]]:
    """``(connection id, time ns, message bytes)`` of the scanned chunks, in file order."""
    with path.open("rb") as f:
        for datapos, size, compression in scan.chunks:
            for op, header, data in _records(_chunk_data(f, datapos, size, compression)):
                if op == _MSGDATA:
                    conn = header.get_uint32("conn")
                    if wanted is None or conn in wanted:
                        yield conn, header.get_time("time"), data


_MSGDATA, _BAGHEADER, _CHUNK, _CONNECTION = 2, 3, 5, 7


def _chunks(f: BinaryIO, scan: Ros1Scan) -> Iterator[tuple[int, int, str]]:
    """Each complete chunk record after the bag header (stops at the first damaged record)."""
    from rosbags.rosbag1.reader import Header, ReaderError, read_uint32

    f.readline()  # the magic, checked by index_missing
    try:
        Header.read(f)
        f.seek(read_uint32(f), os.SEEK_CUR)  # the bag header's padding
        while True:
            header = Header.read(f)
            op = header.get_uint8("op")
            size = read_uint32(f)
            datapos = f.tell()
            if datapos + size > scan.size:
                return  # the record the cut went through
            f.seek(size, os.SEEK_CUR)
            scan.read = f.tell()
            if op == _CHUNK:
                yield datapos, size, header.get_string("compression")
    except ReaderError:
        return  # end of file, or a record header the cut went through


def _chunk_data(f: BinaryIO, datapos: int, size: int, compression: str) -> bytes:
    from rosbags.rosbag1.reader import decompressors, read_bytes

    f.seek(datapos)
    return decompressors[compression](read_bytes(f, size))


def _records(data: bytes) -> Iterator[tuple[int, Any, bytes]]:
    """``(op, header, data)`` of each record inside a chunk's data."""
    from rosbags.rosbag1.reader import Header, read_bytes, read_uint32

    src = io.BytesIO(data)
    while src.tell() < len(data):
        header = Header.read(src)
        yield header.get_uint8("op"), header, read_bytes(src, read_uint32(src))


def _connection(header: Any, data: bytes) -> Any:
    """A rosbags ``Connection`` from a connection record (as rosbags' indexed reader builds it)."""
    from rosbags.interfaces import (
        Connection,
        ConnectionExtRosbag1,
        MessageDefinition,
        MessageDefinitionFormat,
    )
    from rosbags.rosbag1.reader import Header, normalize
    from rosbags.typesys.msg import normalize_msgtype

    fields = Header.read(io.BytesIO(len(data).to_bytes(4, "little") + data))
    latching = fields.get_string("latching") if "latching" in fields else None
    return Connection(
        header.get_uint32("conn"),
        normalize(header.get_string("topic")),
        normalize_msgtype(fields.get_string("type")),
        MessageDefinition(MessageDefinitionFormat.MSG, fields.get_string("message_definition")),
        fields.get_string("md5sum"),
        0,
        ConnectionExtRosbag1(
            fields.get_string("callerid") if "callerid" in fields else None,
            int(latching) if latching not in (None, "") else None,
        ),
        None,
    )
