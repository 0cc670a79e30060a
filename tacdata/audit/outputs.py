"""``audit.json``, ``audit.parquet`` (one row per episode), ``exclude.json`` and the audit's
section of ``report.md``."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from tacdata.audit.episode import EpisodeAudit
from tacdata.audit.options import AuditOptions
from tacdata.audit.session import EpisodeFlags, flag_episodes, session_delays
from tacdata.phases.options import PhaseOptions

__all__ = [
    "AUDIT_FILE",
    "AUDIT_TABLE",
    "EXCLUDE_FILE",
    "audit_rows",
    "audit_section",
    "read_exclusion_list",
    "write_audit",
    "write_exclusion_list",
]

AUDIT_FILE = "audit.json"
AUDIT_TABLE = "audit.parquet"
#: The flagged episodes' indices as a JSON list, what ``lerobot-edit-dataset --operation.type
#: delete_episodes --operation.episode_indices`` takes and ``tacdata.train`` skips.
EXCLUDE_FILE = "exclude.json"
#: Flagged episodes listed one by one in report.md (all are in audit.json).
MAX_REPORT_ROWS = 40

_FLAG_COUNTS: dict[str, Callable[[EpisodeFlags], bool]] = {
    "delay_outlier": lambda f: bool(f.delay_outliers),
    "views_disagree": lambda f: f.views_disagree,
    "dead_view": lambda f: bool(f.dead),
    "frozen_view": lambda f: bool(f.frozen),
    "no_contact": lambda f: f.no_contact,
    "length_mismatch": lambda f: f.length_mismatch,
    "rate_mismatch": lambda f: bool(f.rate_mismatch),
    "drop_burst": lambda f: bool(f.drop_bursts),
    "jitter": lambda f: bool(f.jittery),
}


def write_audit(
    out: Path,
    audits: Sequence[EpisodeAudit],
    *,
    options: AuditOptions,
    phase_options: PhaseOptions,
) -> str:
    """Flag the episodes and write ``audit.json``, ``audit.parquet`` and ``exclude.json``
    into ``out``; returns the Markdown section for ``report.md``."""
    flags = flag_episodes(audits, options=options, phase_options=phase_options)
    flagged = [f for f in flags if f.flagged]
    all_datasets = bool(flags) and all(f.audit.dataset_index is not None for f in flags)
    medians = session_delays(audits)
    data: dict[str, Any] = {
        "options": options.as_dict(),
        "episodes": len(flags),
        "flagged": len(flagged),
        "flags": {name: sum(rule(f) for f in flags) for name, rule in _FLAG_COUNTS.items()},
        "session_delay_frames": _nested(medians),
        "exclude": [f.episode_index for f in flagged],
        "exclude_indices": "dataset episode_index" if all_datasets else "position in this run",
        "flagged_episodes": [
            {
                "episode_index": f.episode_index,
                "run_index": f.run_index,
                "source": f.audit.source,
                "episode": f.audit.episode,
                "reasons": f.reasons(),
            }
            for f in flagged
        ],
    }
    _write_json(Path(out) / AUDIT_FILE, data)
    write_exclusion_list(Path(out) / EXCLUDE_FILE, data["exclude"])
    pq.write_table(audit_rows(flags), Path(out) / AUDIT_TABLE)
    return audit_section(flags, data)


def write_exclusion_list(path: Path, indices: Sequence[int]) -> Path:
    """Write the indices as a JSON list (``[3, 7]``): ``lerobot-edit-dataset --operation.type
    delete_episodes --operation.episode_indices "$(cat FILE)"`` reads exactly this."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(sorted({int(i) for i in indices})) + "\n", encoding="utf-8")
    return path


def read_exclusion_list(path: Path) -> list[int]:
    """The episode indices of an exclusion list (a JSON list of integers)."""
    from tacdata.errors import TacdataError

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise TacdataError(
            f"cannot read exclusion list ({exc}); expected a JSON list such as [3, 7]", file=path
        ) from exc
    if not isinstance(data, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in data):
        raise TacdataError("exclusion list must be a JSON list of episode indices such as [3, 7]", file=path)
    return data


def audit_rows(flags: Sequence[EpisodeFlags]) -> pa.Table:
    """One row per episode: identity, gripper timing, each view's measurements, every flag."""
    views = list(dict.fromkeys(v for f in flags for v in f.audit.views))
    cols: dict[str, list[Any]] = {
        "episode_index": [f.run_index for f in flags],
        "dataset_episode_index": [f.audit.dataset_index for f in flags],
        "source": [f.audit.source for f in flags],
        "episode": [f.audit.episode for f in flags],
        "task": [f.audit.task for f in flags],
        "frames": [f.audit.frames for f in flags],
        "holds": [f.audit.holds for f in flags],
        "fps": [f.audit.fps for f in flags],
        "schema_fps": [f.audit.schema_fps for f in flags],
        "length_mismatch_frames": [f.audit.length_mismatch_frames for f in flags],
        "transition_level": [f.audit.transition_level for f in flags],
        "approach_level": [f.audit.approach_level for f in flags],
        "gripper.rate_hz": [f.audit.gripper.rate_hz for f in flags],
        "gripper.dropped_frames": [f.audit.gripper.dropped_frames for f in flags],
        "gripper.longest_gap_frames": [f.audit.gripper.longest_gap_frames for f in flags],
        "gripper.jitter_ms": [f.audit.gripper.jitter_ms for f in flags],
    }
    for view in views:
        got = [f.audit.views.get(view) for f in flags]
        cols[f"{view}.delay_frames"] = [v.delay_frames if v else None for v in got]
        cols[f"{view}.delay_ms"] = [v.delay_ms if v else None for v in got]
        cols[f"{view}.session_delay_frames"] = [f.session_delay.get(view) for f in flags]
        cols[f"{view}.holds_with_onset"] = [sum(o is not None for o in v.onsets) if v else None for v in got]
        cols[f"{view}.dead"] = [v.dead if v else None for v in got]
        cols[f"{view}.imprint_levels"] = [v.imprint_levels if v else None for v in got]
        cols[f"{view}.longest_repeat_s"] = [v.longest_repeat_s if v else None for v in got]
        cols[f"{view}.frozen"] = [v.frozen if v else None for v in got]
        cols[f"{view}.rate_hz"] = [v.timing.rate_hz if v else None for v in got]
        cols[f"{view}.dropped_frames"] = [v.timing.dropped_frames if v else None for v in got]
        cols[f"{view}.longest_gap_frames"] = [v.timing.longest_gap_frames if v else None for v in got]
        cols[f"{view}.jitter_ms"] = [v.timing.jitter_ms if v else None for v in got]
        cols[f"{view}.bitrate_kbps"] = [v.bitrate_kbps if v else None for v in got]
    for name, rule in _FLAG_COUNTS.items():
        cols[f"flag.{name}"] = [bool(rule(f)) for f in flags]
    cols["flagged"] = [f.flagged for f in flags]
    cols["reasons"] = ["; ".join(f.reasons()) for f in flags]
    return (
        pa.table({k: pa.array(v) for k, v in cols.items()})
        if flags
        else pa.table({k: pa.array([], type=pa.null()) for k in cols})
    )


def audit_section(flags: Sequence[EpisodeFlags], data: dict[str, Any]) -> str:
    """The ``## Audit`` section of report.md."""
    lines = [
        "## Audit",
        "",
        f"{data['episodes']} episodes audited, {data['flagged']} flagged "
        f"(their indices, {data['exclude_indices']}, are in `{EXCLUDE_FILE}`; every measurement in "
        f"`{AUDIT_TABLE}`).",
        "",
        "| flag | episodes |",
        "|---|---|",
        *(f"| {name.replace('_', ' ')} | {n} |" for name, n in data["flags"].items()),
        "",
        "Tactile delay: onset of each view's lag-1 activity at each contact (a sustained rise "
        "above the approach level) minus the hold start from the gripper width, median over the "
        "episode's holds. Session median per view (frames; positive: the view lags the gripper):",
        "",
        "| source | view | median delay (frames) |",
        "|---|---|---|",
    ]
    for source, views in data["session_delay_frames"].items():
        for view, med in views.items():
            lines.append(f"| {source} | {view} | {'n/a' if med is None else f'{med:+.1f}'} |")
    flagged = [f for f in flags if f.flagged]
    if flagged:
        lines += ["", "| episode | index | reasons |", "|---|---|---|"]
        for f in flagged[:MAX_REPORT_ROWS]:
            lines.append(f"| {f.audit.episode} | {f.episode_index} | {'; '.join(f.reasons())} |")
        if len(flagged) > MAX_REPORT_ROWS:
            lines.append(f"\n{len(flagged) - MAX_REPORT_ROWS} more flagged episodes in `{AUDIT_FILE}`.")
    lines.append("")
    return "\n".join(lines)


def _nested(medians: dict[tuple[str, str], float | None]) -> dict[str, dict[str, float | None]]:
    out: dict[str, dict[str, float | None]] = {}
    for (source, view), med in medians.items():
        out.setdefault(source, {})[view] = med
    return out


def _write_json(path: Path, data: object) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
