"""The figures of the Q2 diagnostic (matplotlib, PNG and PDF).

``phases``: (a) activity relative to the episode mean by phase, with standard-error bars and a
dashed line at 1; (b) proportion of frames (and of the change) by phase. ``trace_<task>``: per
task, the median-profile episode's ``c_t`` (dark), measured gripper width (red, second axis)
and phase backgrounds.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from tacdata.phases.contrasts import PHASE_LABELS, EpisodeContrast, Summary, median_profile
from tacdata.phases.tables import FRAMES_FILE, read_episode_frames

__all__ = ["PHASE_COLOURS", "draw_figures", "phase_figure", "task_slug", "trace_figure"]

#: Background and bar colour of each phase.
PHASE_COLOURS = {
    "approach": "#9ecae1",
    "transition": "#fc8d59",
    "sustained": "#a1d99b",
    "post_contact": "#bcbddc",
    "between": "#d9d9d9",
}
_TITLES = {
    "approach": "approach",
    "transition": "transition",
    "sustained": "sustained",
    "post_contact": "post-contact",
    "between": "between",
}


def task_slug(task: str) -> str:
    """A file-name-safe short form of a task text."""
    slug = re.sub(r"[^a-z0-9]+", "_", task.lower()).strip("_")
    return slug[:48] or "task"


def phase_figure(summary: Summary) -> Figure:
    """Fig. "tactile analysis by execution phase": (a) ratios with SE, (b) frame shares."""
    labels = [p for p in PHASE_LABELS if summary.phases[p].episodes > 0] or list(PHASE_LABELS[:4])
    x = np.arange(len(labels))
    colours = [PHASE_COLOURS[p] for p in labels]
    fig = Figure(figsize=(8.0, 3.0), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2)
    ratio = [summary.phases[p].ratio_mean or 0.0 for p in labels]
    se = [summary.phases[p].ratio_se or 0.0 for p in labels]
    ax_a.bar(x, ratio, yerr=se, color=colours, edgecolor="black", linewidth=0.6, capsize=3)
    ax_a.axhline(1.0, color="black", linestyle="--", linewidth=0.8)
    ax_a.set_xticks(x, [_TITLES[p] for p in labels], rotation=20)
    ax_a.set_ylabel("activity / episode mean")
    ax_a.set_title("(a) adjacent tactile change", loc="left", fontsize=10)
    frames = [100 * (summary.phases[p].frame_share_mean or 0.0) for p in labels]
    change = [100 * (summary.phases[p].change_share_mean or 0.0) for p in labels]
    w = 0.38
    ax_b.bar(x - w / 2, frames, w, color=colours, edgecolor="black", linewidth=0.6, label="frames")
    ax_b.bar(
        x + w / 2, change, w, color=colours, edgecolor="black", linewidth=0.6, hatch="//", label="change"
    )
    ax_b.set_xticks(x, [_TITLES[p] for p in labels], rotation=20)
    ax_b.set_ylabel("% of episode")
    ax_b.set_title("(b) proportion of frames", loc="left", fontsize=10)
    ax_b.legend(frameon=False, fontsize=8)
    for ax in (ax_a, ax_b):
        ax.spines[["top", "right"]].set_visible(False)
    fig.suptitle(
        f"Tactile analysis by execution phase ({summary.episodes} episodes, lag {summary.lag})", fontsize=10
    )
    return fig


def trace_figure(
    c_t: np.ndarray,
    kept: np.ndarray,
    width_mm: np.ndarray,
    phase: Sequence[str],
    *,
    fps: float,
    title: str,
) -> Figure:
    """One episode: ``c_t`` (dark, dropped frames left out), width (red) and phase backgrounds."""
    n = len(c_t)
    t = np.arange(n) / fps
    fig = Figure(figsize=(8.0, 2.4), layout="constrained")
    ax = fig.subplots()
    for label, start, end in _runs(phase):
        if label in PHASE_COLOURS:
            ax.axvspan(start / fps, end / fps, color=PHASE_COLOURS[label], alpha=0.55, linewidth=0)
    shown = np.where(kept, c_t, np.nan)
    ax.plot(t, shown, color="#222222", linewidth=0.9)
    ax.set_xlim(0, n / fps if n else 1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tactile activity $c_t$")
    ax2 = ax.twinx()
    ax2.plot(t, width_mm, color="#d62728", linewidth=1.2)
    ax2.set_ylabel("gripper width (mm)", color="#d62728")
    ax2.tick_params(axis="y", colors="#d62728")
    present = [p for p in PHASE_LABELS if p in set(phase)]
    fig.legend(
        handles=[Patch(color=PHASE_COLOURS[p], label=_TITLES[p]) for p in present],
        loc="outside lower center",
        ncols=len(present) or 1,
        fontsize=7,
        frameon=False,
    )
    fig.suptitle(title, fontsize=9)
    return fig


def draw_figures(out: Path, summary: Summary, contrasts: Sequence[EpisodeContrast]) -> list[Path]:
    """Draw every figure into ``out`` as PNG and PDF; returns the files written."""
    written = _save(phase_figure(summary), Path(out) / "phases")
    tasks = sorted({c.task for c in contrasts if c.analysed})
    slugs: set[str] = set()
    for task in tasks:
        members = [i for i, c in enumerate(contrasts) if c.task == task]
        pick = median_profile([contrasts[i] for i in members])
        if pick is None:
            continue
        index = members[pick]
        chosen = contrasts[index]
        rows = read_episode_frames(Path(out) / FRAMES_FILE, index).to_pydict()
        c_t = np.asarray([np.nan if v is None else v for v in rows["c_t"]], dtype=np.float64)
        fig = trace_figure(
            c_t,
            np.asarray(rows["kept"], dtype=bool),
            np.asarray(rows["width_mm"], dtype=np.float64),
            rows["phase"],
            fps=chosen.fps,
            title=f"{task}  ·  median-profile episode {chosen.episode}",
        )
        slug = task_slug(task)
        while slug in slugs:
            slug += "_"
        slugs.add(slug)
        written += _save(fig, Path(out) / f"trace_{slug}")
    return written


def _runs(labels: Sequence[str]) -> list[tuple[str, int, int]]:
    """Contiguous runs ``(label, start, end)`` of equal labels, ``end`` exclusive."""
    runs: list[tuple[str, int, int]] = []
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            runs.append((labels[start], start, i))
            start = i
    return runs


def _save(fig: Figure, stem: Path) -> list[Path]:
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=150)
    fig.savefig(paths[1])
    return paths
