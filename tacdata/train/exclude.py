"""Episodes to leave out of training: the exclusion list ``tacdata audit --exclude-list`` writes.

The file is JSON holding a list of episode indices, e.g. ``[3, 7]``: exactly what
``lerobot-edit-dataset --operation.episode_indices`` takes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = ["ExcludeEpisodes", "read_exclusions"]

ExcludeEpisodes = str | Path | Sequence[int] | None


def read_exclusions(value: ExcludeEpisodes) -> frozenset[int]:
    """Episode indices from an exclusion list file (read by its owner, ``tacdata.audit``) or as given.

    Raises:
        TacdataError: The file is missing, is not JSON, or is not a list of integers.
    """
    if value is None:
        return frozenset()
    if isinstance(value, str | Path):
        from tacdata.audit.outputs import read_exclusion_list

        return frozenset(int(e) for e in read_exclusion_list(Path(value)))
    return frozenset(int(e) for e in value)
