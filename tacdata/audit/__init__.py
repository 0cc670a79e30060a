"""The tactile data audit: per-episode tactile delay behind the gripper, dead and frozen
sensors, episodes without contact, and stream timing and bitrate.

It runs inside the Q2 diagnostic's single decode pass (``run_phases(..., audit=...)``): each
worker audits the episode it has just analysed (:func:`audit_episode`), and the session-level
flags are applied once every episode is in (:func:`flag_episodes`).
"""

from tacdata.audit.episode import EpisodeAudit, ViewAudit, audit_episode
from tacdata.audit.options import AuditOptions
from tacdata.audit.outputs import read_exclusion_list, write_exclusion_list
from tacdata.audit.run import run_audit
from tacdata.audit.session import EpisodeFlags, flag_episodes

__all__ = [
    "AuditOptions",
    "EpisodeAudit",
    "EpisodeFlags",
    "ViewAudit",
    "audit_episode",
    "flag_episodes",
    "read_exclusion_list",
    "run_audit",
    "write_exclusion_list",
]
