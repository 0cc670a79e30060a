"""``report.md``: the summary as tables a person reads, phrased like the paper's paragraph."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tacdata.phases.contrasts import PHASE_LABELS, EpisodeContrast, PhaseSummary, Summary, TaskSummary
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
    "between": "between objects (not a paper phase)",
}


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f}%"


def _x(mean: float | None, se: float | None = None, *, n: int | None = None) -> str:
    """``m ± se x``; with ``n == 1`` the SE is undefined and the text says so."""
    if mean is None:
        return "n/a"
    if se is None:
        return f"{mean:.2f}x (one episode, no SE)" if n == 1 else f"{mean:.2f}x"
    return f"{mean:.2f} ± {se:.2f}x"


def _phase_row(label: str, p: PhaseSummary) -> str:
    return (
        f"| {_PHASE_TITLES[label]} | {_x(p.ratio_mean, p.ratio_se, n=p.episodes)} "
        f"| {_pct(p.frame_share_mean)} | {_pct(p.change_share_mean)} | {p.episodes} |"
    )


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
        weak, strong = summary.per_task[ranked[0][1]], summary.per_task[ranked[-1][1]]
        lines.append(
            f"The effect is weakest on “{ranked[0][1]}” ({_task_ratio(weak)}) and strongest on "
            f"“{ranked[-1][1]}” ({_task_ratio(strong)})"
            + (
                "; with so few episodes per task the ranking is not significant."
                if min(weak.episodes, strong.episodes) < 2
                else " (mean ± SE over episodes)."
            )
        )
    return " ".join(lines)


def _task_ratio(t: TaskSummary) -> str:
    return f"{_x(t.transition_ratio_mean, t.transition_ratio_se)}, {t.episodes} episodes"


def render_report(
    summary: Summary,
    contrasts: Sequence[EpisodeContrast],
    *,
    options: PhaseOptions,
    failures: Sequence[EpisodeFailure] = (),
    warnings: Sequence[str] = (),
    figures: Sequence[str] = (),
    sections: Sequence[str] = (),
) -> str:
    """The whole report as Markdown (``sections``: more Markdown sections, e.g. the audit's)."""
    out = ["# Tactile activity by execution phase (Q2 diagnostic)", "", paragraph(summary), ""]
    if warnings:
        out += ["## Warnings", "", *(f"- {w}" for w in warnings), ""]
    out += [
        "## Phases",
        "",
        f"At lag {summary.lag}.",
        "",
        "| phase | activity / episode mean (± SE over episodes) | share of frames | share of change "
        "| episodes with phase |",
        "|---|---|---|---|---|",
    ]
    out += [_phase_row(label, summary.phases[label]) for label in PHASE_LABELS]
    out += [
        "",
        "Ratios: mean ± standard error (std(ddof=1)/sqrt(n)) over the episodes that have the phase of "
        "`mean(c | phase) / mean(c)`; shares: mean per-episode share of kept frames and of the summed "
        "`c_t`. `between` (travel between holds of multi-object episodes) is not one of the paper's "
        "phases.",
        "",
    ]
    out += _by_lag(summary)
    out += [
        "## Per task",
        "",
        "| task | episodes | " + " | ".join(_PHASE_TITLES[p].split(" (")[0] for p in PHASE_LABELS) + " |",
        "|---|---|" + "---|" * len(PHASE_LABELS),
    ]
    for task, t in summary.per_task.items():
        cells = [
            _x(ps.ratio_mean, ps.ratio_se, n=ps.episodes) if (ps := t.phases.get(p)) else "n/a"
            for p in PHASE_LABELS
        ]
        out.append(f"| {task} | {t.episodes} | " + " | ".join(cells) + " |")
    out += ["", "Activity / episode mean, mean ± SE over the task's episodes.", ""]
    out += ["## Counts", "", "| | |", "|---|---|"]
    out += [
        f"| episodes analysed (with a hold) | {summary.episodes} |",
        f"| episodes without a hold (excluded) | {summary.episodes_without_hold} |",
        f"| episodes shorter than the lag (excluded) | {summary.episodes_too_short} |",
        "| episodes whose streams differ in length beyond the tolerance "
        f"| {summary.episodes_length_mismatch} |",
        f"| episodes whose timestamps contradict the stated rate | {summary.episodes_rate_mismatch} |",
        f"| episodes that failed | {len(failures)} |",
        f"| kept difference frames | {summary.frames:,} |",
        f"| keyframe-artifact frames dropped | {_pct(summary.keyframe_dropped_fraction)} of candidates"
        + (
            f" (none for the intra-only views {', '.join(summary.intra_only_views)})"
            if summary.intra_only_views
            else ""
        )
        + " |",
        "",
    ]
    if summary.sampling:
        out += ["## Sampling", "", "| task | episodes | stride | drawn |", "|---|---|---|---|"]
        out += [
            f"| {task} | {c['episodes']} | {c['stride'] or 'exact'} | {c['drawn']} |"
            for task, c in summary.sampling.items()
        ]
        out.append("")
    if figures:
        out += ["## Figures", "", *(f"![{Path(f).stem}]({f})" for f in figures), ""]
    out += _episode_table(contrasts)
    for section in sections:
        out += [section, ""]
    if failures:
        out += ["## Failed episodes", ""]
        out += [f"- {f.source} {f.episode or ''}: {f.error.message}" for f in failures]
        out.append("")
    out += ["## Options", "", "| option | value |", "|---|---|"]
    out += [f"| {k} | {v} |" for k, v in options.as_dict().items()]
    out.append("")
    return "\n".join(out)


def _by_lag(summary: Summary) -> list[str]:
    """The robustness comparison: the same contrasts at every lag, side by side."""
    if len(summary.by_lag) < 2:
        return []
    lags = sorted(summary.by_lag)
    rows = [
        "## Robustness across lags",
        "",
        "The same contrasts from the same decode at each lag (the paper repeats lag 1 at lag 5).",
        "",
        "| | " + " | ".join(f"lag {k}" for k in lags) + " |",
        "|---|" + "---|" * len(lags),
    ]
    by = [summary.by_lag[k] for k in lags]
    rows.append("| episodes | " + " | ".join(str(s.episodes) for s in by) + " |")
    rows.append("| kept frames | " + " | ".join(f"{s.frames:,}" for s in by) + " |")
    rows.append("| keyframe drops | " + " | ".join(_pct(s.keyframe_dropped_fraction) for s in by) + " |")
    for label in PHASE_LABELS:
        title = _PHASE_TITLES[label].split(" (")[0]
        rows.append(
            f"| {title} activity | "
            + " | ".join(
                _x(s.phases[label].ratio_mean, s.phases[label].ratio_se, n=s.phases[label].episodes)
                for s in by
            )
            + " |"
        )
    tr = [s.phases["transition"] for s in by]
    rows.append("| transition share of frames | " + " | ".join(_pct(p.frame_share_mean) for p in tr) + " |")
    rows.append("| transition share of change | " + " | ".join(_pct(p.change_share_mean) for p in tr) + " |")
    rows.append(
        "| transition > sustained | "
        + " | ".join(_pct(s.transition_gt_sustained_fraction) for s in by)
        + " |"
    )
    rows.append("")
    return rows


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
    sections: Sequence[str] = (),
) -> Path:
    """Write ``report.md`` into ``out``."""
    path = Path(out) / REPORT_FILE
    text = render_report(
        summary,
        contrasts,
        options=options,
        failures=failures,
        warnings=warnings,
        figures=figures,
        sections=sections,
    )
    path.write_text(text, encoding="utf-8")
    return path
