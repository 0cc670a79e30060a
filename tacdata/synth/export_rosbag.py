"""Write a synthetic folder session as ROS 1 bags or ROS 2 bags (sqlite3 or MCAP storage).

Messages come from :mod:`tacdata.synth.export_common`; they are built with ``rosbags``'
typestores (ROS 1 Noetic, latest ROS 2, plus ``foxglove_msgs/msg/CompressedVideo``) and written
with ``rosbags``' own writers. One bag per episode (same relative path as the episode folder),
or the whole session in one bag with ``/episode`` markers (``split=True``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tacdata.errors import TacdataError
from tacdata.synth.export_common import ImageMode, Outgoing, as_uint8, write_session

__all__ = ["ROS_TYPES", "RosMessages", "export_rosbag"]

#: Outgoing kind -> ROS message type.
ROS_TYPES: dict[str, str] = {
    "image": "sensor_msgs/msg/Image",
    "jpeg": "sensor_msgs/msg/CompressedImage",
    "video": "foxglove_msgs/msg/CompressedVideo",
    "joints": "sensor_msgs/msg/JointState",
    "array": "std_msgs/msg/Float64MultiArray",
    "float": "std_msgs/msg/Float64",
    "text": "std_msgs/msg/String",
    "bool": "std_msgs/msg/Bool",
}


class RosMessages:
    """Build and serialise ROS messages for :class:`Outgoing` items.

    Args:
        ros_version: 1 (ROS 1 serialisation) or 2 (CDR).
    """

    def __init__(self, ros_version: int) -> None:
        from tacdata.sources.rosbag.decoders import standard_typestore

        self.ros_version = ros_version
        self.typestore = standard_typestore(ros_version)
        self._types = self.typestore.types

    def msgtype(self, item: Outgoing) -> str:
        """ROS type of an item."""
        return ROS_TYPES[item.kind]

    def msgdef(self, msgtype: str) -> tuple[str, str]:
        """Message definition text and hash (md5 for ROS 1, RIHS01 for ROS 2)."""
        text, md5 = self.typestore.generate_msgdef(msgtype, ros_version=self.ros_version)
        return text, md5 if self.ros_version == 1 else self.typestore.hash_rihs01(msgtype)

    def serialize(self, item: Outgoing) -> bytes | memoryview:
        """The item as a serialised ROS message."""
        msg = self.build(item)
        data: bytes | memoryview
        if self.ros_version == 1:
            data = self.typestore.serialize_ros1(msg, ROS_TYPES[item.kind])
        else:
            data = self.typestore.serialize_cdr(msg, ROS_TYPES[item.kind])
        return data

    def build(self, item: Outgoing) -> Any:
        """The item as a rosbags message object."""
        t = self._types
        f = item.fields
        kind = item.kind
        if kind in ("float", "text", "bool"):
            value = {"float": "value", "text": "text", "bool": "flag"}[kind]
            return t[ROS_TYPES[kind]](data=f[value])
        if kind == "array":
            layout = t["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
            return t[ROS_TYPES[kind]](layout=layout, data=np.asarray(f["values"], dtype=np.float64))
        stamp = t["builtin_interfaces/msg/Time"](
            sec=item.stamp_ns // 1_000_000_000, nanosec=item.stamp_ns % 1_000_000_000
        )
        if kind == "video":
            return t[ROS_TYPES[kind]](
                timestamp=stamp, frame_id="", data=as_uint8(f["data"]), format=f["format"]
            )
        header = self._header(stamp)
        if kind == "image":
            rgb = np.ascontiguousarray(f["rgb"])
            h, w = rgb.shape[:2]
            return t[ROS_TYPES[kind]](
                header=header,
                height=h,
                width=w,
                encoding="rgb8",
                is_bigendian=0,
                step=w * 3,
                data=rgb.reshape(-1),
            )
        if kind == "jpeg":
            return t[ROS_TYPES[kind]](header=header, format="jpeg", data=as_uint8(f["jpeg"]))
        empty = np.zeros(0, dtype=np.float64)
        return t[ROS_TYPES[kind]](
            header=header,
            name=list(f["names"]),
            position=np.asarray(f["position"], dtype=np.float64),
            velocity=empty,
            effort=empty,
        )

    def _header(self, stamp: Any) -> Any:
        header = self._types["std_msgs/msg/Header"]
        if self.ros_version == 1:
            return header(seq=0, stamp=stamp, frame_id="")
        return header(stamp=stamp, frame_id="")


def export_rosbag(
    session: Path,
    out: Path,
    *,
    ros_version: Literal[1, 2] = 1,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
    images: ImageMode = "mixed",
    split: bool = False,
    marker: Literal["bool", "string"] = "bool",
    chunk_size: int = 1024 * 1024,
) -> list[Path]:
    """Write the folder session under ``session`` as bags under ``out``; return the bags written.

    Args:
        session: Root of a folder session (``tacdata synth`` output).
        out: Output folder (created).
        ros_version: 1 for ``.bag`` files, 2 for ROS 2 bag folders.
        storage: ROS 2 storage plugin.
        images: ``mixed`` (raw, JPEG and H.265 packets) or ``packets`` (every camera as packets).
        split: One bag for the whole session, episodes delimited by ``/episode`` markers.
        marker: Marker message type when ``split``: ``std_msgs/Bool`` or ``std_msgs/String``.
        chunk_size: ROS 1: uncompressed bytes per chunk (smaller chunks: finer recovery of a cut
            bag; ``rosbag record`` writes 768 KiB).
    """
    codec = RosMessages(ros_version)
    suffix = ".bag" if ros_version == 1 else ""
    return write_session(
        session,
        out,
        suffix=suffix,
        images=images,
        split=split,
        marker=marker,
        write=lambda target, messages: _write_bag(target, messages, codec, ros_version, storage, chunk_size),
    )


def _write_bag(
    target: Path,
    messages: Iterator[Outgoing],
    codec: RosMessages,
    ros_version: int,
    storage: str,
    chunk_size: int,
) -> None:
    """Write messages to a new bag at ``target`` (replacing nothing: it must not exist)."""
    if target.exists():
        raise TacdataError(f"refusing to overwrite {target}; remove it first", file=target)
    if ros_version == 1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(target)
        writer.set_compression(Writer1.CompressionFormat.LZ4)
        writer.chunk_threshold = chunk_size
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(target, version=9, storage_plugin=plugin)
    connections: dict[str, Any] = {}
    add: Callable[[str, str], Any] = lambda topic, msgtype: writer.add_connection(  # noqa: E731
        topic, msgtype, typestore=codec.typestore
    )
    with writer:
        for item in messages:
            conn = connections.get(item.topic)
            if conn is None:
                conn = connections[item.topic] = add(item.topic, codec.msgtype(item))
            writer.write(conn, item.log_ns, codec.serialize(item))
