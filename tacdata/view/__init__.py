"""Episodes in rerun: videos as the viewer's own video, time series column-wise, one screen."""

from tacdata.view.blueprint import build_blueprint
from tacdata.view.episode import EpisodeLog
from tacdata.view.log import APPLICATION_ID, HevcMode, is_dataset, view
from tacdata.view.raw import log_raw_episode
from tacdata.view.timeline import FRAME_INDEX, TIMESTAMP, SampleTimes
from tacdata.view.video import VideoLog, VideoMethod, log_video

__all__ = [
    "APPLICATION_ID",
    "FRAME_INDEX",
    "TIMESTAMP",
    "EpisodeLog",
    "HevcMode",
    "SampleTimes",
    "VideoLog",
    "VideoMethod",
    "build_blueprint",
    "is_dataset",
    "log_raw_episode",
    "log_video",
    "view",
]
