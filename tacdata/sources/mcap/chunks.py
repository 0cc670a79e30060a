"""Fast reads of indexed MCAP chunks: only the wanted channels' messages are materialised.

``mcap``'s reader parses every record of every chunk into Python objects, which dominates
reading one topic out of a busy file. Here a chunk is located from its index, decompressed
once, CRC-checked, and its records are skipped by their length prefix unless they are
messages of a wanted channel (record layout per the MCAP specification).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from tacdata.errors import SourceError

__all__ = ["indexed_messages"]

_RECORD = struct.Struct("<BQ")
_CHUNK = struct.Struct("<QQQI")
_MESSAGE = struct.Struct("<HIQQ")
_OP_CHUNK = 0x06
_OP_MESSAGE = 0x05


def indexed_messages(
    f: IO[bytes],
    summary: Any,
    channel_ids: set[int] | None,
    *,
    path: Path,
    window: tuple[int, int] | None = None,
) -> Iterator[tuple[int, int, int, bytes]]:
    """``(channel_id, log_time, publish_time, data)`` of the wanted channels, in file order.

    Chunks whose log-time range misses ``window`` (``[start_ns, stop_ns)``) are skipped unread.

    Raises:
        SourceError: A chunk is not where its index says, fails to decompress, or fails its CRC.
    """
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if window is not None and (
            index.message_end_time < window[0] or index.message_start_time >= window[1]
        ):
            continue
        listed = index.message_index_offsets
        if channel_ids is not None and listed and not channel_ids.intersection(listed):
            continue
        records = _chunk_records(f, index, path)
        yield from _messages(records, channel_ids, index.chunk_start_offset, path)


def _chunk_records(f: IO[bytes], index: Any, path: Path) -> bytes:
    offset = index.chunk_start_offset
    f.seek(offset)
    raw = f.read(index.chunk_length)
    try:
        opcode, _ = _RECORD.unpack_from(raw, 0)
        if opcode != _OP_CHUNK:
            raise ValueError(f"opcode {opcode:#x} where the index puts a chunk")
        _, _, size, crc = _CHUNK.unpack_from(raw, 9)
        pos = 9 + _CHUNK.size
        (clen,) = struct.unpack_from("<I", raw, pos)
        compression = raw[pos + 4 : pos + 4 + clen].decode()
        pos += 4 + clen
        (dlen,) = struct.unpack_from("<Q", raw, pos)
        data = raw[pos + 8 : pos + 8 + dlen]
        if len(data) != dlen:
            raise ValueError(f"chunk holds {len(data)} of its {dlen} bytes")
        records = _decompress(data, compression, size)
    except Exception as exc:  # struct.error, zstd/lz4 errors, unicode errors: all a damaged chunk
        raise SourceError(
            f"MCAP chunk at byte {offset} is corrupt ({type(exc).__name__}: {exc})", file=path
        ) from exc
    if crc and zlib.crc32(records) != crc:
        raise SourceError(f"MCAP chunk at byte {offset} is corrupt (CRC mismatch)", file=path)
    return records


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        out: bytes = lz4.frame.decompress(data)
        return out
    if compression == "":
        return data
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _messages(
    records: bytes, channel_ids: set[int] | None, offset: int, path: Path
) -> Iterator[tuple[int, int, int, bytes]]:
    view = memoryview(records)
    pos, end = 0, len(records)
    try:
        while pos < end:
            opcode, length = _RECORD.unpack_from(view, pos)
            pos += 9
            if opcode == _OP_MESSAGE:
                channel, _, log_time, publish_time = _MESSAGE.unpack_from(view, pos)
                if channel_ids is None or channel in channel_ids:
                    yield channel, log_time, publish_time, bytes(view[pos + _MESSAGE.size : pos + length])
            pos += length
    except struct.error as exc:
        raise SourceError(f"MCAP chunk at byte {offset} has a malformed record ({exc})", file=path) from exc
