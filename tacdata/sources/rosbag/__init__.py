"""ROS 1 bags and ROS 2 bags (sqlite3 or MCAP storage) through ``rosbags``, no ROS needed."""

from tacdata.sources.rosbag.source import discover_bags, open_bags, probe_bags
from tacdata.sources.rosbag.store import BagStore

__all__ = ["BagStore", "discover_bags", "open_bags", "probe_bags"]
