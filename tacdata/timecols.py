"""Time columns in CSV files: which names are accepted and their units.

Raw rigs write ``timestamp`` (seconds), ``timestamp_s``, ``timestamp_ms``, ``timestamp_us``
or ``timestamp_ns``; the unit comes from the name. Inside tacdata time is integer ns.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["TIME_COLUMNS", "find_time_column", "to_ns"]

#: Accepted time column names and their nanoseconds per unit.
TIME_COLUMNS: dict[str, int] = {
    "timestamp_ns": 1,
    "timestamp_us": 1_000,
    "timestamp_ms": 1_000_000,
    "timestamp_s": 1_000_000_000,
    "timestamp": 1_000_000_000,
}


def find_time_column(columns: Sequence[str]) -> str | None:
    """The first accepted time column present in ``columns`` (finest unit first)."""
    for name in TIME_COLUMNS:
        if name in columns:
            return name
    return None


def to_ns(values: np.ndarray, column: str) -> np.ndarray:
    """Convert a time column to int64 nanoseconds, exactly for integer input."""
    scale = TIME_COLUMNS[column]
    if np.issubdtype(values.dtype, np.integer):
        return values.astype(np.int64) * scale
    return np.round(values.astype(np.float64) * scale).astype(np.int64)
