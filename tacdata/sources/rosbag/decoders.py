"""Decoders for bag connections, built from the bag's own message definitions.

Each connection gets a typestore registered from its embedded definition (ROS 1 ``msg`` text,
ROS 2 ``msg``/``idl``); when the bag has none (or an empty one, as some ROS 1 tools write) the
standard typestore of the ROS version is used, provided its definition hash matches. Factories
may decline a connection (mcap's pattern); the first that accepts wins and is cached.

ROS 1 messages longer than their definition by a few bytes (RealSense bags append 4 bytes to
every ``sensor_msgs/Image``) decode with the padding ignored and the defect recorded.

ROS 2: an empty embedded definition is the correct definition of a field-less message
(``test_msgs/msg/Empty``); an embedded definition that does not decode the messages (a stub
``rcl_interfaces/msg/Log`` of one field) gives way to the standard definition, and that is noted.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

from tacdata.errors import DecodeError

__all__ = ["MAX_TRAILING_BYTES", "Ros1Decoders", "Ros2Decoders", "folder_typestore", "ros_type_name"]

#: Trailing bytes after a ROS 1 message that are ignored (and reported) rather than refused.
MAX_TRAILING_BYTES = 16

#: ROS 1 and ROS 2 definitions of ``foxglove_msgs/CompressedVideo`` (not in rosbags' stores).
FOXGLOVE_VIDEO_ROS1 = "time timestamp\nstring frame_id\nuint8[] data\nstring format\n"
FOXGLOVE_VIDEO_ROS2 = "builtin_interfaces/Time timestamp\nstring frame_id\nuint8[] data\nstring format\n"
FOXGLOVE_VIDEO = "foxglove_msgs/msg/CompressedVideo"


def ros_type_name(name: str) -> str:
    """``pkg/Name`` and ``pkg/msg/Name`` -> ``pkg/msg/Name`` (rosbags' spelling)."""
    parts = [p for p in name.replace(".", "/").split("/") if p]
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return "/".join(parts)


def _new_standard_typestore(ros_version: int) -> Any:
    """rosbags' typestore of ROS 1 Noetic or the latest ROS 2, plus Foxglove's video message."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.LATEST)
    text = FOXGLOVE_VIDEO_ROS1 if ros_version == 1 else FOXGLOVE_VIDEO_ROS2
    store.register(get_types_from_msg(text, FOXGLOVE_VIDEO))
    return store


#: The standard typestore of a ROS version, shared (rosbags compiles code per type).
standard_typestore = cache(_new_standard_typestore)


def _own_typestore(connection: Any, typename: str, *, ros_version: int = 1) -> Any | None:
    """A typestore from the connection's embedded definition, or ``None`` when it has none.

    A ROS 2 ``msg`` definition of zero bytes defines a message without fields; in ROS 1 an
    empty definition means the recorder left it out.
    """
    from rosbags.interfaces import MessageDefinitionFormat

    msgdef = connection.msgdef
    if msgdef.format is MessageDefinitionFormat.NONE:
        return None
    if not msgdef.data.strip() and not (ros_version == 2 and msgdef.format is MessageDefinitionFormat.MSG):
        return None
    return _typestore_from(msgdef.format is MessageDefinitionFormat.MSG, msgdef.data, typename)


@cache
def _typestore_from(is_msg: bool, data: str, typename: str) -> Any:
    """Typestores are cached by definition: rosbags generates (and compiles) code per type."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    if is_msg:
        store.register(get_types_from_msg(data, typename))
    else:
        sep = "=" * 80 + "\n"
        for part in data.split(sep):
            if part.strip():
                text = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
                store.register(get_types_from_idl(text))
    return store


@cache
def folder_typestore(msg_paths: tuple[str, ...], ros_version: int) -> tuple[Any, dict[str, Path]]:
    """:func:`standard_typestore`'s types plus every ``<package>/msg/<Name>.msg`` under ``msg_paths``.

    Also returns each type's file. Files that do not parse are left out (the type then stays
    unknown and its error names the folders searched).
    """
    from rosbags.typesys import get_types_from_msg

    files: dict[str, Path] = {}
    for folder in msg_paths:
        root = Path(folder).expanduser()
        if not root.is_dir():
            raise DecodeError(f"msg_paths folder {root} does not exist; point it at your message packages")
        for msg in sorted(root.rglob("*.msg")):
            if msg.parent.name == "msg":
                files.setdefault(f"{msg.parent.parent.name}/msg/{msg.stem}", msg)
    store = _new_standard_typestore(ros_version)  # a store of its own: the shared one stays standard
    found: dict[str, Any] = {}
    for name, path in files.items():
        if name in store.fielddefs:
            continue  # a standard type: its standard definition stays
        try:
            found.update(get_types_from_msg(path.read_text(), name))
        except Exception:  # rosbags' parser raises several kinds; the type stays unknown
            continue
    try:
        store.register(found)
    except Exception:  # one type refers to a type found nowhere: register those that stand alone
        for name, fielddefs in found.items():
            try:
                store.register({name: fielddefs})
            except Exception:  # rosbags raises TypesysError; this type stays unknown
                continue
    return store, files


class Ros1Decoders:
    """Decoders of ROS 1 connections (one typestore per connection, tolerant of padding)."""

    def __init__(self, msg_paths: tuple[str, ...] = ()) -> None:
        self.trailing: dict[str, int] = {}
        self.msg_paths = tuple(msg_paths)

    def decoder_for(self, connection: Any) -> Callable[[bytes], Any] | None:
        """A decoder for a ROS 1 connection, or ``None`` when this is not a ROS 1 connection."""
        if type(connection.ext).__name__ != "ConnectionExtRosbag1":
            return None
        typename = ros_type_name(connection.msgtype)
        store = _typestore(connection, typename, ros_version=1, msg_paths=self.msg_paths)
        msgdef = store.get_msgdef(typename)

        def decode(data: bytes) -> Any:
            try:
                message, pos = msgdef.deserialize_ros1(data, 0, msgdef.cls, store)
            except Exception as exc:  # rosbags raises struct.error, IndexError, UnicodeDecodeError
                raise DecodeError(f"{connection.msgtype} message does not decode ({exc})") from exc
            extra = len(data) - pos
            if extra < 0 or extra > MAX_TRAILING_BYTES:
                raise DecodeError(
                    f"{connection.msgtype} message is {len(data)} bytes but its definition reads {pos} "
                    f"(defect: {extra:+d} bytes); the bag is corrupt or its message definition is wrong"
                )
            if extra:
                self.trailing[connection.topic] = extra
            return message

        return decode


class Ros2Decoders:
    """Decoders of ROS 2 CDR connections (one typestore per connection)."""

    def __init__(self, msg_paths: tuple[str, ...] = ()) -> None:
        #: Topic to the reason its embedded definition was replaced by the standard one.
        self.fallbacks: dict[str, str] = {}
        self.msg_paths = tuple(msg_paths)

    def decoder_for(self, connection: Any) -> Callable[[bytes], Any] | None:
        """A decoder for a ROS 2 connection, or ``None`` when this is not a ROS 2 connection."""
        if type(connection.ext).__name__ != "ConnectionExtRosbag2":
            return None
        fmt = connection.ext.serialization_format
        if fmt != "cdr":
            raise DecodeError(f"serialization format {fmt!r} is not supported (only cdr)")
        typename = ros_type_name(connection.msgtype)
        stores = [_typestore(connection, typename, ros_version=2, msg_paths=self.msg_paths)]
        standard = standard_typestore(2)
        if stores[0] is not standard and typename in standard.fielddefs:
            stores.append(standard)

        def decode(data: bytes) -> Any:
            try:
                return stores[0].deserialize_cdr(data, typename)
            except Exception as exc:  # rosbags raises SerdeError, struct.error, ...
                problem = str(exc).strip() or type(exc).__name__
                if len(stores) > 1:
                    try:
                        message = stores[1].deserialize_cdr(data, typename)
                    except Exception:  # the embedded definition's error is the one to report
                        pass
                    else:
                        del stores[0]  # this connection decodes with the standard definition from now on
                        self.fallbacks[connection.topic] = (
                            f"its embedded {connection.msgtype} definition does not decode the messages "
                            f"({problem}); the standard ROS 2 definition does and is used"
                        )
                        return message
                raise DecodeError(f"{connection.msgtype} message does not decode ({problem})") from exc

        return decode


def _typestore(connection: Any, typename: str, *, ros_version: int, msg_paths: tuple[str, ...] = ()) -> Any:
    try:
        store = _own_typestore(connection, typename, ros_version=ros_version)
    except Exception as exc:  # rosbags' parsers raise TypesysError and parser errors
        store = None
        reason = f"its embedded definition does not parse ({str(exc).splitlines()[0][:120]})"
    else:
        reason = "the bag has no message definition for it"
    if store is not None and typename in store.fielddefs:
        return store
    standard, files = (
        folder_typestore(msg_paths, ros_version) if msg_paths else (standard_typestore(ros_version), {})
    )
    where = f"the definition in {files[typename]}" if typename in files else "the standard definition"
    if typename not in standard.fielddefs:
        package, _, name = typename.partition("/msg/")
        wanted = f"{package}/msg/{name}.msg"
        fix = (
            f"no {wanted} under msg_paths ({', '.join(msg_paths)})"
            if msg_paths
            else f"point the source option msg_paths at the folder holding its package ({wanted})"
        )
        raise DecodeError(
            f"cannot decode {connection.msgtype}: {reason} and it is not a standard ROS {ros_version} "
            f"type; {fix}"
        )
    if ros_version == 1 and connection.digest:
        have = standard.generate_msgdef(typename)[1]
        if have != connection.digest and connection.digest != "*":
            raise DecodeError(
                f"cannot decode {connection.msgtype}: {reason} and {where}'s md5 {have} "
                f"differs from the bag's {connection.digest}"
            )
    return standard
