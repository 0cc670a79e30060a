"""The TacPAC Q2 diagnostic: tactile activity by execution phase, from gripper width alone.

``analyse_episode`` is a pure per-episode function (process pools, Ray tasks);
``run_phases`` analyses many episodes and writes every output.
"""

from tacdata.phases.contrasts import EpisodeContrast, Summary, episode_contrast, summarise
from tacdata.phases.episode import EpisodeAnalysis, analyse_episode
from tacdata.phases.options import PhaseOptions
from tacdata.phases.run import run_phases
from tacdata.phases.segment import PHASES, Phase

__all__ = [
    "PHASES",
    "EpisodeAnalysis",
    "EpisodeContrast",
    "Phase",
    "PhaseOptions",
    "Summary",
    "analyse_episode",
    "episode_contrast",
    "run_phases",
    "summarise",
]
