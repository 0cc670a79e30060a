"""Raw teleop sessions stored as folders of MP4 videos and CSV files (the Flexiv layout)."""

from tacdata.sources.folder.reader import FolderEpisode, discover_episodes

__all__ = ["FolderEpisode", "discover_episodes"]
