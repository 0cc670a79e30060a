"""``report.md``: the summary as tables a person reads, phrased like the paper's paragraph."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tacdata.phases.contrasts import PHASE_LABELS, EpisodeContrast, Summary
from tacdata.phases.jobs import EpisodeFailure
from tacdata.phases.options import PhaseOptions

__all__ = ["render_report", "write_report"]

REPORT_FILE = "report.md"
#: Episodes listed one by one in the report (the rest are in episodes.parquet).
MAX_EPISODE_ROWS = 60

_PHASE_TITLES = {
    "approach": "approach",
    "transition": "contact transition",
    "sustained": "sustained contact",
    "post_contact": "post-contact",
    "between": "between objects",
}


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f}%"


def _x(mean: float | None, se: float | None = None) -> str:
    if mean is None:
        return "n/a"
    return f"{mean:.2f}x" if se is None else f"{mean:.2f} ± {se:.2f}x"


def paragraph(summary: Summary) -> str:
    """The headline result in the words of the paper's Q2 paragraph."""
    if summary.episodes == 0:
        return (
            f"No episode had a hold ({summary.episodes_without_hold} episodes without one), so no "
            "phase contrast is defined."
        )
    ph = summary.phases
    tr = ph["transition"]
    lines = [
        f"Over {summary.episodes} episodes ({summary.frames:,} frames after exclusions; keyframe "
        f"removal dropped {_pct(summary.keyframe_dropped_fraction)} of frames"
        + (
            f"; {summary.episodes_without_hold} episodes without a hold excluded"
            if summary.episodes_without_hold
            else ""
        )
        + f"), at lag {summary.lag}, transition windows hold {_pct(tr.frame_share_mean)} of frames "
        f"and {_pct(tr.change_share_mean)} of the change.",
        f"Activity inside the contact-transition windows is {_x(tr.ratio_mean, tr.ratio_se)} the "
        f"episode mean, against {_x(ph['approach'].ratio_mean, ph['approach'].ratio_se)} while "
        f"approaching, {_x(ph['sustained'].ratio_mean, ph['sustained'].ratio_se)} during sustained "
        f"contact and {_x(ph['post_contact'].ratio_mean, ph['post_contact'].ratio_se)} after release.",
        f"Contact-transition activity exceeds the sustained-contact level in "
        f"{_pct(summary.transition_gt_sustained_fraction)} of episodes and the approach level in "
        f"{_pct(summary.transition_gt_approach_fraction)}.",
    ]
    ranked = sorted(
        ((t.transition_ratio_mean, name) for name, t in summary.per_task.items() if t.transition_ratio_mean),
        key=lambda p: p[0],
    )
    if len(ranked) >= 2:
        lines.append(
            f"The effect is weakest on “{ranked[0][1]}” ({ranked[0][0]:.1f}x) and strongest on "
            f"“{ranked[-1][1]}” ({ranked[-1][0]:.1f}x)."
        )
    return " ".join(lines)


def render_report(
    summary: Summary,
    contrasts: Sequence[EpisodeContrast],
    *,
    options: PhaseOptions,
    failures: Sequence[EpisodeFailure] = (),
    warnings: Sequence[str] = (),
    figures: Sequence[str] = (),
) -> str:
    """The whole report as Markdown."""
    out = ["# Tactile activity by execution phase (Q2 diagnostic)", "", paragraph(summary), ""]
    if warnings:
        out += ["## Warnings", "", *(f"- {w}" for w in warnings), ""]
    out += [
        "## Phases",
        "",
        "| phase | activity / episode mean | frames | change | episodes with phase |",
        "|---|---|---|---|---|",
    ]
    for label in PHASE_LABELS:
        p = summary.phases[label]
        out.append(
            f"| {_PHASE_TITLES[label]} | {_x(p.ratio_mean, p.ratio_se)} | {_pct(p.frame_share_mean)} "
            f"| {_pct(p.change_share_mean)} | {p.episodes} |"
        )
    out += [
        "",
        "Ratios: mean ± standard error over episodes of `mean(c | phase) / mean(c)`; frames and change: "
        "mean per-episode share of kept frames and of the summed `c_t`.",
        "",
        "## Per task",
        "",
        "| task | episodes | transition activity / episode mean |",
        "|---|---|---|",
    ]
    for task, t in summary.per_task.items():
        out.append(f"| {task} | {t.episodes} | {_x(t.transition_ratio_mean, t.transition_ratio_se)} |")
    out += ["", "## Counts", "", "| | |", "|---|---|"]
    out += [
        f"| episodes analysed (with a hold) | {summary.episodes} |",
        f"| episodes without a hold (excluded) | {summary.episodes_without_hold} |",
        f"| episodes that failed | {len(failures)} |",
        f"| kept difference frames | {summary.frames:,} |",
        f"| keyframe-artifact frames dropped | {_pct(summary.keyframe_dropped_fraction)} of candidates |",
        "",
    ]
    if figures:
        out += ["## Figures", "", *(f"![{Path(f).stem}]({f})" for f in figures), ""]
    out += _episode_table(contrasts)
    if failures:
        out += ["## Failed episodes", ""]
        out += [f"- {f.source} {f.episode or ''}: {f.error.message}" for f in failures]
        out.append("")
    out += ["## Options", "", "| option | value |", "|---|---|"]
    out += [f"| {k} | {v} |" for k, v in options.as_dict().items()]
    out.append("")
    return "\n".join(out)


def _episode_table(contrasts: Sequence[EpisodeContrast]) -> list[str]:
    rows = [
        "## Episodes",
        "",
        "| episode | task | frames | holds | dropped | transition | sustained | approach |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in contrasts[:MAX_EPISODE_ROWS]:
        rows.append(
            f"| {c.episode} | {c.task} | {c.frames} | {c.holds} | {c.dropped} | {_x(c.ratio('transition'))} "
            f"| {_x(c.ratio('sustained'))} | {_x(c.ratio('approach'))} |"
        )
    if len(contrasts) > MAX_EPISODE_ROWS:
        rows.append(f"\n{len(contrasts) - MAX_EPISODE_ROWS} more episodes in `episodes.parquet`.")
    rows.append("")
    return rows


def write_report(
    out: Path,
    summary: Summary,
    contrasts: Sequence[EpisodeContrast],
    *,
    options: PhaseOptions,
    failures: Sequence[EpisodeFailure] = (),
    warnings: Sequence[str] = (),
    figures: Sequence[str] = (),
) -> Path:
    """Write ``report.md`` into ``out``."""
    path = Path(out) / REPORT_FILE
    text = render_report(
        summary, contrasts, options=options, failures=failures, warnings=warnings, figures=figures
    )
    path.write_text(text, encoding="utf-8")
    return path
