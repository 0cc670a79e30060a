"""Shared reading of message-based recordings (MCAP, ROS 1 and ROS 2 bags).

Format packages (:mod:`tacdata.sources.mcap`, :mod:`tacdata.sources.rosbag`) implement a
:class:`MessageStore`; :class:`MessageEpisode` turns a store into an ``EpisodeReader`` whose
streams are topics, converting decoded messages to frames and table rows.
"""

from tacdata.sources.messages.episode import MessageEpisode
from tacdata.sources.messages.markers import split_episodes
from tacdata.sources.messages.options import SourceOptions, TimeSource, TruncatedPolicy, schema_source_options
from tacdata.sources.messages.store import MessageStore, RawMessage, TopicInfo
from tacdata.sources.messages.types import MessageKind, message_kind, normalize_type
from tacdata.sources.messages.video import Packet

__all__ = [
    "MessageEpisode",
    "MessageKind",
    "MessageStore",
    "Packet",
    "RawMessage",
    "SourceOptions",
    "TimeSource",
    "TopicInfo",
    "TruncatedPolicy",
    "message_kind",
    "normalize_type",
    "schema_source_options",
    "split_episodes",
]
