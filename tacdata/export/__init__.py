"""Exports of tacdata datasets to other layouts: LeRobot v2.1 for upstream TacPAC's own scripts."""

from tacdata.export.lerobot_v21 import ExportResult, export_v21

__all__ = ["ExportResult", "export_v21"]
