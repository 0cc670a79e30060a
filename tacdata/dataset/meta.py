"""Read a LeRobot dataset's metadata directly (pyarrow/json), tolerant of broken datasets.

``tacdata check`` and ``tacdata info`` must report on datasets LeRobot itself refuses to
open (older format versions, missing files, inconsistent counts), so they read the files
here rather than through ``LeRobotDataset``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from tacdata.dataset.format import LEGACY_META_FILE
from tacdata.errors import DatasetError

__all__ = ["DatasetMeta", "read_meta"]


@dataclass(frozen=True)
class DatasetMeta:
    """What the metadata files say: ``info.json``, the episode table, tasks and stats.

    ``episodes`` holds the rows of ``meta/episodes`` without their per-episode statistics.
    """

    root: Path
    info: dict[str, Any]
    episodes: list[dict[str, Any]]
    tasks: list[str]
    stats: dict[str, Any] | None
    tacdata: dict[str, Any] | None

    @property
    def version(self) -> str:
        return str(self.info.get("codebase_version", "unknown"))

    @property
    def fps(self) -> float:
        return float(self.info.get("fps") or 0)

    @property
    def features(self) -> dict[str, Any]:
        return dict(self.info.get("features") or {})

    @property
    def video_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if isinstance(f, dict) and f.get("dtype") == "video"]


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DatasetError(f"missing {path.name}: not a LeRobot dataset (v2.0 or later)", file=path) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path.name} is not valid JSON ({exc})", file=path) from exc


def read_meta(root: Path) -> DatasetMeta:
    """Read the metadata of a LeRobot dataset (v3.0; v2.x episode lists too).

    Raises:
        DatasetError: ``meta/info.json`` is missing or unreadable (not a LeRobot dataset).
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"dataset folder {root} does not exist", file=root)
    info = _json(root / "meta" / "info.json")
    if not isinstance(info, dict):
        raise DatasetError("info.json must hold a JSON object", file=root / "meta" / "info.json")
    episodes: list[dict[str, Any]] = []
    tasks: list[str] = []
    if str(info.get("codebase_version", "")).startswith("v3"):
        for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
            try:
                columns = [c for c in pq.read_schema(path).names if not c.startswith("stats/")]
                episodes += pq.read_table(path, columns=columns).to_pylist()
            except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ...
                raise DatasetError(f"episode metadata is unreadable ({exc})", file=path) from exc
        tasks_path = root / "meta" / "tasks.parquet"
        if tasks_path.is_file():
            try:
                table = pq.read_table(tasks_path).to_pandas()
            except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ...
                raise DatasetError(f"the task list is unreadable ({exc})", file=tasks_path) from exc
            tasks = [str(t) for t in table.index] if "task" not in table else [str(t) for t in table["task"]]
    else:
        episodes = _jsonl(root / "meta" / "episodes.jsonl")
        tasks = [str(t.get("task")) for t in _jsonl(root / "meta" / "tasks.jsonl")]
    stats_path = root / "meta" / "stats.json"
    stats = _json(stats_path) if stats_path.is_file() else None
    tac_path = root / LEGACY_META_FILE
    tacdata = _json(tac_path) if tac_path.is_file() else None
    return DatasetMeta(root=root, info=info, episodes=episodes, tasks=tasks, stats=stats, tacdata=tacdata)


def _jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    rows = []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines()):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise DatasetError(f"line {i + 1} is not valid JSON ({exc})", file=path) from exc
    return rows
