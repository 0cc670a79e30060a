"""Raw rig recordings to LeRobot v3.0 datasets on the shared visuo-tactile canvas."""

from tacdata.ingest.episode import StagedEpisode, StagedVideo, plan_video_features, stage_episode
from tacdata.ingest.events import EpisodeStatus, ProgressEvent, ProgressKind
from tacdata.ingest.options import IngestOptions, TactileMode, VideoFeature, VideoKind
from tacdata.ingest.result import IngestResult, WrittenEpisode
from tacdata.ingest.run import ingest

__all__ = [
    "EpisodeStatus",
    "IngestOptions",
    "IngestResult",
    "ProgressEvent",
    "ProgressKind",
    "StagedEpisode",
    "StagedVideo",
    "TactileMode",
    "VideoFeature",
    "VideoKind",
    "WrittenEpisode",
    "ingest",
    "plan_video_features",
    "stage_episode",
]
