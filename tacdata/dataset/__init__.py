"""Reading, checking and summarising LeRobot datasets (tacdata's and third-party ones)."""

from tacdata.dataset.check import check_dataset
from tacdata.dataset.info import dataset_info, format_info
from tacdata.dataset.meta import DatasetMeta, read_meta
from tacdata.dataset.report import CheckReport, Finding, Level

__all__ = [
    "CheckReport",
    "DatasetMeta",
    "Finding",
    "Level",
    "check_dataset",
    "dataset_info",
    "format_info",
    "read_meta",
]
