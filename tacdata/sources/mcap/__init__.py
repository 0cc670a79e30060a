"""MCAP recordings (ROS 2 CDR, protobuf, JSON and ROS 1 channels) through the ``mcap`` library."""

from tacdata.sources.mcap.source import discover_mcap, open_mcap, probe_mcap
from tacdata.sources.mcap.store import McapStore

__all__ = ["McapStore", "discover_mcap", "open_mcap", "probe_mcap"]
