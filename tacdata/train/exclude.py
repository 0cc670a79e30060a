"""Episodes to leave out of training: the exclusion list ``tacdata audit --exclude-list`` writes.

The file is JSON holding a list of episode indices, e.g. ``[3, 7]``: exactly what
``lerobot-edit-dataset --operation.episode_indices`` takes.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from tacdata.errors import DatasetError

__all__ = ["ExcludeEpisodes", "read_exclusions"]

ExcludeEpisodes = str | Path | Sequence[int] | None


def read_exclusions(value: ExcludeEpisodes) -> frozenset[int]:
    """Episode indices from a JSON list file, or a sequence of indices as given.

    Raises:
        DatasetError: The file is missing, is not JSON, or is not a list of integers.
    """
    if value is None:
        return frozenset()
    if isinstance(value, str | Path):
        path = Path(value)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise DatasetError(
                "exclusion list not found (write one with `tacdata audit DATASET --exclude-list FILE`)",
                file=path,
            ) from None
        except json.JSONDecodeError as exc:
            raise DatasetError(f"exclusion list is not JSON ({exc})", file=path) from exc
        if not isinstance(data, list) or not all(
            isinstance(e, int) and not isinstance(e, bool) for e in data
        ):
            raise DatasetError(
                f"exclusion list must be a JSON list of episode indices like [3, 7], got {str(data)[:60]}",
                file=path,
            )
        return frozenset(int(e) for e in data)
    return frozenset(int(e) for e in value)
