"""Write a synthetic folder session as MCAP: ROS 2 CDR channels, or Foxglove protobuf video.

``encoding="ros2"``: every channel is a ROS 2 message in CDR (serialised with ``rosbags``'
typestore, schema ``ros2msg``), the file has the ``ros2`` profile, as ``ros2 bag record``
writes. ``encoding="protobuf"``: images and video are Foxglove protobuf messages
(``foxglove.CompressedVideo`` H.265 tactile + H.264 RGB with ``images="packets"``, or
``foxglove.RawImage``/``foxglove.CompressedImage`` with ``images="mixed"``), numeric streams
and text are JSON channels named after their ROS types. Files are written with ``mcap``'s writer.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tacdata.errors import TacdataError
from tacdata.synth.export_common import ImageMode, Outgoing, write_session
from tacdata.synth.export_rosbag import ROS_TYPES, RosMessages

__all__ = ["export_mcap", "write_mcap"]

_FOXGLOVE_TYPES = {"image": "RawImage", "jpeg": "CompressedImage", "video": "CompressedVideo"}


def export_mcap(
    session: Path,
    out: Path,
    *,
    encoding: Literal["ros2", "protobuf"] = "ros2",
    images: ImageMode = "mixed",
    split: bool = False,
    marker: Literal["bool", "string"] = "bool",
    compression: Literal["zstd", "lz4", "none"] = "zstd",
    chunk_size: int = 1024 * 1024,
) -> list[Path]:
    """Write the folder session under ``session`` as MCAP files under ``out``; return the files.

    Args:
        session: Root of a folder session (``tacdata synth`` output).
        out: Output folder (created).
        encoding: ``ros2`` (CDR) or ``protobuf`` (Foxglove schemas, JSON tables).
        images: ``mixed`` (raw, JPEG and H.265 packets) or ``packets`` (every camera as packets).
        split: One file for the whole session, episodes delimited by ``/episode`` markers.
        marker: Marker message type when ``split``.
        compression: Chunk compression.
        chunk_size: Target chunk size in bytes (smaller chunks: finer recovery of a cut file).
    """
    return write_session(
        session,
        out,
        suffix=".mcap",
        images=images,
        split=split,
        marker=marker,
        write=lambda target, messages: _write(target, messages, encoding, compression, chunk_size),
    )


def write_mcap(
    target: Path,
    messages: Iterable[Outgoing],
    *,
    encoding: Literal["ros2", "protobuf"] = "ros2",
    compression: Literal["zstd", "lz4", "none"] = "zstd",
    chunk_size: int = 1024 * 1024,
) -> Path:
    """Write any sequence of :class:`Outgoing` messages to a new MCAP file (tests build odd files)."""
    _write(Path(target), iter(messages), encoding, compression, chunk_size)
    return Path(target)


def _write(
    target: Path, messages: Iterator[Outgoing], encoding: str, compression: str, chunk_size: int
) -> None:
    from mcap.writer import CompressionType, Writer

    if target.exists():
        raise TacdataError(f"refusing to overwrite {target}; remove it first", file=target)
    channel = _RosChannels() if encoding == "ros2" else _FoxgloveChannels()
    tmp = target.with_name(target.name + ".partial")
    with tmp.open("wb") as f:
        writer = Writer(f, compression=CompressionType[compression.upper()], chunk_size=chunk_size)
        writer.start(profile="ros2" if encoding == "ros2" else "", library="tacdata.synth.export_mcap")
        channels: dict[str, int] = {}
        for item in messages:
            cid = channels.get(item.topic)
            if cid is None:
                cid = channels[item.topic] = channel.register(writer, item)
            writer.add_message(
                cid, log_time=item.log_ns, data=bytes(channel.serialize(item)), publish_time=item.publish_ns
            )
        writer.finish()  # type: ignore[no-untyped-call]  # mcap's Writer.finish has no annotations
    tmp.replace(target)


class _RosChannels:
    """ROS 2 CDR channels with ``ros2msg`` schemas."""

    def __init__(self) -> None:
        self._ros = RosMessages(2)

    def register(self, writer: Any, item: Outgoing) -> int:
        msgtype = self._ros.msgtype(item)
        text, _ = self._ros.msgdef(msgtype)
        schema = writer.register_schema(name=msgtype, encoding="ros2msg", data=text.encode())
        channel: int = writer.register_channel(topic=item.topic, message_encoding="cdr", schema_id=schema)
        return channel

    def serialize(self, item: Outgoing) -> bytes | memoryview:
        return self._ros.serialize(item)


class _FoxgloveChannels:
    """Foxglove protobuf image/video channels, JSON channels for everything else."""

    def register(self, writer: Any, item: Outgoing) -> int:
        if item.kind in _FOXGLOVE_TYPES:
            from mcap_protobuf.schema import register_schema

            schema = register_schema(writer, _proto_class(item.kind))
            channel: int = writer.register_channel(
                topic=item.topic, message_encoding="protobuf", schema_id=schema
            )
            return channel
        msgtype = ROS_TYPES[item.kind]
        schema = writer.register_schema(name=msgtype, encoding="jsonschema", data=b"{}")
        channel = writer.register_channel(topic=item.topic, message_encoding="json", schema_id=schema)
        return channel  # noqa: RET504 (typed above: mcap's writer is untyped)

    def serialize(self, item: Outgoing) -> bytes:
        if item.kind in _FOXGLOVE_TYPES:
            data: bytes = _proto(item).SerializeToString()
            return data
        return json.dumps(_json(item)).encode()


def _proto_class(kind: str) -> Any:
    import importlib

    name = _FOXGLOVE_TYPES[kind]
    return getattr(importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2"), name)


def _proto(item: Outgoing) -> Any:
    msg = _proto_class(item.kind)()
    msg.timestamp.seconds, msg.timestamp.nanos = divmod(item.stamp_ns, 1_000_000_000)
    f = item.fields
    if item.kind == "video":
        msg.data, msg.format = f["data"], f["format"]
    elif item.kind == "jpeg":
        msg.data, msg.format = f["jpeg"], "jpeg"
    else:
        rgb = np.ascontiguousarray(f["rgb"])
        msg.height, msg.width = rgb.shape[:2]
        msg.encoding, msg.step, msg.data = "rgb8", rgb.shape[1] * 3, rgb.tobytes()
    return msg


def _json(item: Outgoing) -> dict[str, Any]:
    f = item.fields
    if item.kind == "joints":
        sec, nsec = divmod(item.stamp_ns, 1_000_000_000)
        return {
            "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": ""},
            "name": list(f["names"]),
            "position": [float(v) for v in f["position"]],
            "velocity": [],
            "effort": [],
        }
    if item.kind == "array":
        return {"layout": {"dim": [], "data_offset": 0}, "data": [float(v) for v in f["values"]]}
    value = {"float": "value", "text": "text", "bool": "flag"}[item.kind]
    return {"data": f[value]}
