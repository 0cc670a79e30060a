"""A synthetic Flexiv + InTac tactile rig that writes realistic raw teleop sessions."""

from tacdata.synth.recorder import GROUND_TRUTH_FILE, EpisodeTruth, SynthConfig, record_session
from tacdata.synth.tasks import PRESETS, TaskPreset, get_preset

__all__ = [
    "GROUND_TRUTH_FILE",
    "PRESETS",
    "EpisodeTruth",
    "SynthConfig",
    "TaskPreset",
    "get_preset",
    "record_session",
]
