"""The small interface an MCAP file or a bag presents to :class:`MessageEpisode`.

A store lists its topics and yields raw messages in recording (file) order; decoding is a
separate step so that reading only timestamps never pays for decoding payloads. Decoders come
from factories that may decline a channel (mcap's pattern) and are cached per channel.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

__all__ = ["MessageStore", "RawMessage", "TopicInfo"]


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a recording.

    Attributes:
        topic: Topic name (the stream name).
        msgtype: Message type as recorded (``sensor_msgs/msg/Image``, ``foxglove.CompressedVideo``).
        encoding: Message encoding (``cdr``, ``ros1``, ``protobuf``, ``json``, ...).
        count: Number of messages, when the index or summary says so.
    """

    topic: str
    msgtype: str
    encoding: str
    count: int | None = None


@dataclass(frozen=True)
class RawMessage:
    """One undecoded message.

    Attributes:
        topic: Topic it was recorded on.
        channel: Store-specific channel id (selects the decoder).
        log_time_ns: When the recorder wrote it, in nanoseconds.
        publish_time_ns: When it was published (equal to ``log_time_ns`` where not recorded).
        data: Serialized payload.
    """

    topic: str
    channel: int
    log_time_ns: int
    publish_time_ns: int
    data: bytes | memoryview


@runtime_checkable
class MessageStore(Protocol):
    """A readable recording: an MCAP file, a ROS 1 bag or a ROS 2 bag."""

    @property
    def path(self) -> Path:
        """File or bag directory."""
        ...

    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name."""
        ...

    def start_ns(self) -> int:
        """Log time of the earliest message in nanoseconds (0 when empty)."""
        ...

    def messages(
        self, topics: Collection[str] | None = None, *, window: tuple[int, int] | None = None
    ) -> Iterator[RawMessage]:
        """Raw messages of ``topics`` (all when ``None``) in recording order.

        ``window``: only messages logged in ``[start_ns, stop_ns)`` (stores skip whole chunks
        outside it, so an episode of a long recording is read without scanning the rest).
        """
        ...

    def decode(self, message: RawMessage) -> Any:
        """Decode one message with its channel's cached decoder.

        Raises:
            DecodeError: No decoder accepts the channel, or the payload is malformed.
        """
        ...

    def metadata(self) -> dict[str, Any]:
        """File-level metadata (MCAP metadata records, ROS 2 ``custom_data``)."""
        ...

    def files(self) -> list[Path]:
        """Every file the recording is stored in."""
        ...

    def notes(self) -> list[str]:
        """Recoveries applied while reading (fallback reads, tolerated defects)."""
        ...
