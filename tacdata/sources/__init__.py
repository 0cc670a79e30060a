"""Readers of raw recordings behind one small interface (:class:`EpisodeReader`)."""

from tacdata.sources.base import EpisodeReader, Frame, StreamInfo, StreamKind, Table
from tacdata.sources.registry import open_episodes, register_source

__all__ = ["EpisodeReader", "Frame", "StreamInfo", "StreamKind", "Table", "open_episodes", "register_source"]
