"""The TacPAC Q2 diagnostic: tactile activity by execution phase, from gripper width alone."""

from tacdata.phases.episode import EpisodeAnalysis, analyse_episode
from tacdata.phases.options import PhaseOptions
from tacdata.phases.segment import PHASES, Phase

__all__ = ["PHASES", "EpisodeAnalysis", "Phase", "PhaseOptions", "analyse_episode"]
