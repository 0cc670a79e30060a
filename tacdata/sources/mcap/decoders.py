"""Decoder factories for MCAP channels (mcap's pattern: a factory may decline a channel).

Tried in order: ROS 2 CDR (``mcap-ros2-support``), protobuf (``mcap-protobuf-support``), JSON,
and ROS 1 (through ``rosbags``' message parser). Each returns a callable ``bytes -> message``
or ``None`` when the channel's encoding is not its own.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from mcap.decoder import DecoderFactory
from mcap.records import Schema

__all__ = ["JsonDecoderFactory", "Ros1DecoderFactory", "default_factories"]


class JsonDecoderFactory(DecoderFactory):
    """``json`` channels (any schema, or none): messages become dicts."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
        if message_encoding != "json":
            return None
        return lambda data: json.loads(bytes(data).decode("utf-8"))


class Ros1DecoderFactory(DecoderFactory):
    """``ros1`` channels with a ``ros1msg`` schema, parsed by ``rosbags``."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], Any] | None:
        if message_encoding != "ros1" or schema is None or schema.encoding != "ros1msg":
            return None
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.EMPTY)
        name = schema.name if "/msg/" in schema.name else schema.name.replace("/", "/msg/", 1)
        store.register(get_types_from_msg(schema.data.decode(), name))
        return lambda data: store.deserialize_ros1(data, name)


def default_factories() -> list[DecoderFactory]:
    """The factories tacdata tries, in order."""
    from mcap_protobuf.decoder import DecoderFactory as ProtobufFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2Factory

    return [Ros2Factory(), ProtobufFactory(), JsonDecoderFactory(), Ros1DecoderFactory()]
