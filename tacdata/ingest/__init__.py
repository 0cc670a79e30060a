"""Raw rig recordings to LeRobot v3.0 datasets on the shared visuo-tactile canvas."""

from tacdata.ingest.episode import StagedEpisode, StagedVideo, plan_video_features, stage_episode
from tacdata.ingest.options import IngestOptions, TactileMode, VideoFeature, VideoKind
from tacdata.ingest.run import IngestResult, ProgressEvent, ingest

__all__ = [
    "IngestOptions",
    "IngestResult",
    "ProgressEvent",
    "StagedEpisode",
    "StagedVideo",
    "TactileMode",
    "VideoFeature",
    "VideoKind",
    "ingest",
    "plan_video_features",
    "stage_episode",
]
