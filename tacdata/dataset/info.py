"""``tacdata info``: episodes, frames, tasks, features, canvas layout and alignment summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tacdata.dataset.provenance import EpisodeProvenance, ProvenanceLoss, episode_ranges
from tacdata.dataset.reader import TacdataDataset

__all__ = ["dataset_info", "format_info"]


def dataset_info(root: Path) -> dict[str, Any]:
    """A JSON-ready summary of a dataset (reads metadata only, decodes nothing).

    Raises:
        DatasetError: ``meta/info.json`` is missing or unreadable.
    """
    dataset = TacdataDataset.open(Path(root))
    meta = dataset.meta
    features = {
        k: {"dtype": f.get("dtype"), "shape": list(f.get("shape") or []), "names": f.get("names")}
        for k, f in meta.features.items()
        if isinstance(f, dict)
    }
    info: dict[str, Any] = {
        "root": str(meta.root),
        "format": meta.version,
        "robot_type": meta.info.get("robot_type"),
        "fps": meta.info.get("fps"),
        "episodes": len(meta.episodes),
        "frames": sum(int(e.get("length") or 0) for e in meta.episodes),
        "tasks": meta.tasks,
        "features": features,
    }
    if dataset.is_tacdata:
        layout, schema = dataset.layout, dataset.schema
        info["canvas"] = layout.to_dict() if layout is not None else None
        info["canvas_key"] = dataset.canvas_key
        info["video_features"] = {k: v.describe() for k, v in dataset.videos.items()}
        info["schema"] = schema.name if schema is not None else None
        loss = dataset.provenance_loss()
        per_episode = []
        for ep in dataset.episodes:
            prov = dataset.provenance(ep)
            per_episode.append(_episode_summary(ep.index, ep.length, prov, task=ep.task, loss=loss))
        info["per_episode"] = per_episode
        info["provenance_lost"] = (
            {
                "episodes": list(loss.episodes),
                "fields": list(loss.lost),
                "kept": list(loss.kept),
                "command": loss.command,
            }
            if loss is not None
            else None
        )
        versions = [p["tacdata_version"] for p in per_episode if p.get("tacdata_version")]
        info["tacdata_version"] = versions[-1] if versions else None
    return info


def _episode_summary(
    index: int, length: int, prov: EpisodeProvenance | None, *, task: str, loss: ProvenanceLoss | None
) -> dict[str, Any]:
    if prov is None:  # lost in a LeRobot edit: say which fields, keep what LeRobot still has
        lost = list(loss.lost) if loss is not None else []
        return {
            "episode_index": index,
            "length": length,
            "source_id": None,
            "task": task,
            "provenance": False,
            "provenance_lost": lost,
        }
    streams = prov.alignment.streams.values()
    return {
        "episode_index": index,
        "source_id": prov.source_id,
        "length": length,
        "task": prov.task,
        "held": sum(s.held for s in streams),
        "dropped": sum(s.dropped for s in streams),
        "max_offset_ms": max((s.max_offset_ms for s in streams), default=0.0),
        "warnings": len(prov.warnings),
        "tacdata_version": prov.tacdata_version,
        "provenance": True,
    }


def format_info(info: dict[str, Any]) -> str:
    """The summary as readable text."""
    lines = [
        f"dataset   {info['root']}",
        f"format    {info['format']}  robot_type {info.get('robot_type')}  fps {info.get('fps')}",
        f"episodes  {info['episodes']}  frames {info['frames']}",
        "tasks     " + ("; ".join(info["tasks"]) or "none"),
        "features",
    ]
    for key, f in info["features"].items():
        lines.append(f"  {key:45s} {f['dtype']:8s} {tuple(f['shape'])}")
    if info.get("canvas"):
        c = info["canvas"]
        lines.append(
            f"canvas    {info.get('canvas_key')}: {c['height']}x{c['width']}, seam x={c.get('seam_x')}"
        )
        for t in c["tiles"]:
            lines.append(
                f"  {t['name']:30s} {t['kind']:8s} x={t['x']:<4d} y={t['y']:<4d} {t['w']}x{t['h']} {t['fit']}"
            )
    if info.get("video_features"):
        lines.append("videos")
        for key, v in info["video_features"].items():
            lines.append(
                f"  {key:45s} {v['kind']:8s} "
                + (
                    f"source bitstream (fallback {v['codec']} crf={v.get('crf')} gop={v['gop']}) copy"
                    if v.get("mode") == "copy"
                    else f"{v['codec']} crf={v.get('crf')} gop={v['gop']} {v['mode']}"
                )
            )
    if info.get("per_episode"):
        lines.append("alignment (per episode: held / dropped frames over all streams, max offset)")
        for e in info["per_episode"]:
            if not e["provenance"]:
                lines.append(f"  {e['episode_index']:>4}  {e['length']} frames  (provenance lost)")
                continue
            lines.append(
                f"  {e['episode_index']:>4}  {e['source_id']}  {e['length']} frames  held {e['held']}  "
                f"dropped {e['dropped']}  max {e['max_offset_ms']:.1f} ms"
                + (f"  ({e['warnings']} warnings)" if e["warnings"] else "")
            )
    lost = info.get("provenance_lost")
    if lost:
        lines.append(
            f"provenance lost for episodes {episode_ranges(lost['episodes'])}: {', '.join(lost['fields'])} "
            f"(kept: {', '.join(lost['kept'])}); restore: {lost['command']}"
        )
    return "\n".join(lines)
