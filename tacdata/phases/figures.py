"""The figures of the Q2 diagnostic (matplotlib, PNG and PDF).

``phases``: (a) activity relative to the episode mean by phase, with standard-error bars (over
episodes) and a dashed line at 1; (b) proportion of frames and of the change by phase. ``trace_<task>``: per
task, the median-profile episode's ``c_t`` (dark), measured gripper width (red, second axis)
and phase backgrounds.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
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


def _or_nan(value: float | None) -> float:
    return float("nan") if value is None else value


def task_slug(task: str) -> str:
    """A file-name-safe short form of a task text."""
    slug = re.sub(r"[^a-z0-9]+", "_", task.lower()).strip("_")
    return slug[:48] or "task"


def phase_figure(summary: Summary) -> Figure:
    """Fig. "tactile analysis by execution phase": (a) ratios with SE bars, (b) frame and change shares.

    Error bars are the standard error over episodes; a phase seen in one episode has no SE and
    gets no bar (said under the axis), never a zero-height one. Each bar carries its episode
    count. With no analysed episode the figure says so instead of drawing empty axes.
    """
    fig = Figure(figsize=(8.4, 3.4), layout="constrained")
    if summary.episodes == 0:
        ax = fig.subplots()
        ax.axis("off")
        ax.text(
            0.5,
            0.5,
            f"No episode had a hold ({summary.episodes_without_hold} without one, "
            f"{summary.episodes_too_short} shorter than the lag): no phase contrast is defined.",
            ha="center",
            va="center",
            wrap=True,
        )
        fig.suptitle(f"Tactile analysis by execution phase (lag {summary.lag})", fontsize=10)
        return fig
    labels = [p for p in PHASE_LABELS if summary.phases[p].episodes > 0]
    x = np.arange(len(labels))
    colours = [PHASE_COLOURS[p] for p in labels]
    ticks = [_TITLES[p] + ("*" if p == "between" else "") for p in labels]
    ax_a, ax_b = fig.subplots(1, 2)
    ratio = [summary.phases[p].ratio_mean or 0.0 for p in labels]
    se = [_or_nan(summary.phases[p].ratio_se) for p in labels]
    ax_a.bar(x, ratio, color=colours, edgecolor="black", linewidth=0.6)
    defined = [i for i, e in enumerate(se) if np.isfinite(e)]
    if defined:
        ax_a.errorbar(
            x[defined],
            [ratio[i] for i in defined],
            yerr=[se[i] for i in defined],
            fmt="none",
            ecolor="black",
            capsize=3,
            linewidth=0.8,
            label="± SE over episodes",
        )
        ax_a.legend(frameon=False, fontsize=7, loc="upper right")
    for i, p in enumerate(labels):
        ax_a.annotate(
            f"n={summary.phases[p].episodes}",
            (x[i], ratio[i] + (se[i] if np.isfinite(se[i]) else 0.0)),
            textcoords="offset points",
            xytext=(0, 2),
            ha="center",
            fontsize=6,
        )
    ax_a.axhline(1.0, color="black", linestyle="--", linewidth=0.8)
    ax_a.set_xticks(x, ticks, rotation=20)
    ax_a.set_ylabel(f"activity / episode mean (lag {summary.lag})")
    ax_a.set_title("(a) tactile change relative to the episode mean", loc="left", fontsize=9)
    notes = []
    undefined = [_TITLES[p] for i, p in enumerate(labels) if not np.isfinite(se[i])]
    if undefined:
        notes.append(f"no SE bar for {', '.join(undefined)}: one episode")
    if "between" in labels:
        notes.append("*between: travel between holds, not one of the paper's phases")
    if notes:
        ax_a.set_xlabel("; ".join(notes), fontsize=6)
    frames = [100 * (summary.phases[p].frame_share_mean or 0.0) for p in labels]
    change = [100 * (summary.phases[p].change_share_mean or 0.0) for p in labels]
    w = 0.38
    ax_b.bar(x - w / 2, frames, w, color=colours, edgecolor="black", linewidth=0.6, label="share of frames")
    ax_b.bar(
        x + w / 2,
        change,
        w,
        color=colours,
        edgecolor="black",
        linewidth=0.6,
        hatch="//",
        label="share of change (sum of $c_t$)",
    )
    ax_b.set_xticks(x, ticks, rotation=20)
    ax_b.set_ylabel("% of episode (mean over episodes)")
    ax_b.set_title("(b) proportion of frames and of change", loc="left", fontsize=9)
    ax_b.legend(frameon=False, fontsize=7)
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
    lag: int = 1,
) -> Figure:
    """One episode: ``c_t`` (dark, dropped frames left out as gaps), width (red) and phase
    backgrounds; the ``c_t`` axis names its unit and lag, the legend the gaps and the caveat
    that ``c_t``'s scale depends on the stored bitrate."""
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
    ax.set_ylabel(f"$c_t$, lag {lag}\n(8-bit levels, mean |ΔI|)", fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(t, width_mm, color="#d62728", linewidth=1.2)
    ax2.set_ylabel("gripper width (mm)", color="#d62728")
    ax2.tick_params(axis="y", colors="#d62728")
    present = [p for p in PHASE_LABELS if p in set(phase)]
    handles: list[Artist] = [Patch(color=PHASE_COLOURS[p], label=_TITLES[p]) for p in present]
    handles.append(
        Line2D([], [], color="#222222", linewidth=0.9, label="$c_t$ (gaps: keyframe differences dropped)")
    )
    handles.append(Line2D([], [], color="#d62728", linewidth=1.2, label="gripper width"))
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=min(len(handles), 4),
        fontsize=7,
        frameon=False,
    )
    fig.suptitle(
        title + "\n$c_t$ scale depends on the stored bitrate: compare shapes, not heights, across episodes",
        fontsize=8,
    )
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
            lag=summary.lag,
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
