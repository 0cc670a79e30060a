"""Run the Q2 diagnostic over many episodes and write every output into one folder.

Episodes are independent: each is one call of :func:`analyse_job` (in-process, in a process
pool with ``workers > 1``, or as a Ray task), and the results reduce into one summary.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from tacdata.errors import DatasetError, TacdataError
from tacdata.executor import Executor, LocalExecutor
from tacdata.outpath import resolve_output
from tacdata.phases.contrasts import EpisodeContrast, Summary, episode_contrast, summarise
from tacdata.phases.episode import EpisodeAnalysis, analyse_episode
from tacdata.phases.jobs import DatasetRigOptions, EpisodeFailure, EpisodeJob, Plan
from tacdata.phases.options import PhaseOptions
from tacdata.phases.plan import SamplingRule, plan_sources
from tacdata.phases.report import write_report
from tacdata.phases.tables import EPISODES_FILE, FRAMES_FILE, FramesWriter, write_episodes
from tacdata.schema import RigSchema

if TYPE_CHECKING:
    from tacdata.audit.options import AuditOptions

__all__ = ["Outcome", "analyse_job", "iter_outcomes", "run_phases", "write_outputs"]

SUMMARY_FILE = "summary.json"
ERRORS_FILE = "errors.json"
RUN_FILE = "run.json"
#: Warn when keyframe-artifact removal drops more than this fraction of candidate frames.
MAX_DROPPED_FRACTION = 0.10

#: What one episode yields: its analysis, or why it failed.
Outcome = EpisodeAnalysis | EpisodeFailure


def analyse_job(
    job: EpisodeJob, options: PhaseOptions, decode_threads: bool = False, audit: AuditOptions | None = None
) -> Outcome:
    """Analyse one planned episode (and audit it, with ``audit``) from one decode; a library
    error becomes an :class:`EpisodeFailure`."""
    try:
        analysis = analyse_episode(
            job.reader,
            options=options,
            gripper=job.rig.gripper,
            tactile_streams=list(job.rig.tactile_streams),
            fps=job.rig.fps,
            task=job.task,
            source=job.source,
            decode_threads=decode_threads,
            thumbnails=audit is not None,
        )
        if audit is not None:
            from tacdata.audit.episode import audit_episode

            # the per-view traces served the audit; they need not travel back to the caller
            analysis = replace(analysis, audit=audit_episode(analysis, job.reader, audit), views=())
        return analysis
    except TacdataError as exc:
        return EpisodeFailure.of(job.source, job.episode, exc)


def iter_outcomes(
    jobs: Sequence[EpisodeJob],
    *,
    options: PhaseOptions,
    workers: int = 1,
    decode_threads: bool = False,
    executor: Executor | None = None,
    audit: AuditOptions | None = None,
) -> Iterator[Outcome]:
    """Analyse (and with ``audit`` audit) jobs in order through ``executor`` (``None``:
    ``workers`` at a time on this machine, this process and ``workers - 1`` others)."""
    runner = executor or LocalExecutor(workers)
    yield from runner.map(
        partial(analyse_job, options=options, decode_threads=decode_threads, audit=audit), jobs
    )


def run_phases(
    sources: Sequence[str | Path],
    out_dir: str | Path,
    *,
    options: PhaseOptions | None = None,
    schema: RigSchema | str | Path | None = None,
    per_task: int | None = None,
    sampling: SamplingRule = SamplingRule.STRIDE,
    dataset_rig: DatasetRigOptions | None = None,
    audit: AuditOptions | None = None,
    workers: int = 1,
    decode_threads: bool = False,
    figures: bool = True,
    write_back: bool = False,
    progress: Callable[[Outcome], None] | None = None,
    warn: Callable[[str], None] | None = None,
    on_plan: Callable[[int], None] | None = None,
    executor: Executor | None = None,
) -> Summary:
    """Analyse every episode of ``sources`` and write the Q2 outputs into ``out_dir``.

    Writes ``summary.json``, ``episodes.parquet``, ``frames.parquet``, ``report.md``, the
    figures (PNG and PDF), ``errors.json`` (episodes that failed, with their error) and
    ``run.json`` (sources and options).

    Args:
        sources: Raw session roots (folder layout, or any registered source) or LeRobot datasets.
        out_dir: Output folder (created; existing outputs are replaced).
        options: Protocol thresholds (``None``: the paper's).
        schema: Rig schema for raw sources (object, YAML path, or ``None`` for the shipped
            Flexiv schema). Datasets use the schema stored with them.
        per_task: About this many episodes per task, at a fixed stride.
        sampling: How ``per_task`` draws (:class:`~tacdata.phases.plan.SamplingRule`).
        dataset_rig: Gripper feature and tactile keys of datasets tacdata did not write.
        audit: Also audit every episode from the same decode (:mod:`tacdata.audit`): writes
            ``audit.json``, ``audit.parquet`` and a section of ``report.md``.
        workers: Episodes analysed in parallel, one process each.
        decode_threads: Let each decoder use several threads.
        figures: Also draw the figures.
        write_back: Add per-frame ``c_t``, kept mask and phase labels to each dataset source.
        progress: Called with each episode's outcome as it finishes (first with each episode
            that failed to open).
        warn: Called with each warning (GOP too short, canvas only, ...).
        on_plan: Called with the number of episodes (to analyse, or failed to open) before
            the first one starts.
        executor: Where episodes are analysed (:mod:`tacdata.executor`, e.g. a Ray cluster);
            ``None``: ``workers`` local processes.

    Raises:
        TacdataError: A source cannot be opened or the schema is invalid.
    """
    options = options or PhaseOptions()
    out = resolve_output(Path(out_dir), cwd_ok=True)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatasetError(f"cannot create the output folder {out} ({exc.strerror})", file=out) from exc
    plan = plan_sources(sources, schema=schema, per_task=per_task, sampling=sampling, dataset_rig=dataset_rig)
    for message in plan.warnings:
        if warn is not None:
            warn(message)
    if on_plan is not None:  # episodes that failed to open count as done, each reported now
        on_plan(len(plan.jobs) + len(plan.failures))
    if progress is not None:
        for failure in plan.failures:
            progress(failure)
    outcomes = iter_outcomes(
        plan.jobs,
        options=options,
        workers=workers,
        decode_threads=decode_threads,
        executor=executor,
        audit=audit,
    )
    summary, contrasts, failures, audits = write_outputs(
        out, outcomes, plan=plan, options=options, progress=progress, warn=warn
    )
    for message in _summary_warnings(summary):
        plan.warnings.append(message)
        if warn is not None:
            warn(message)
    sections: list[str] = []
    if audit is not None:
        from tacdata.audit.outputs import write_audit

        sections.append(write_audit(out, audits, options=audit, phase_options=options))  # type: ignore[arg-type]
    drawn: list[str] = []
    if figures:
        from tacdata.phases.figures import draw_figures

        drawn = [p.name for p in draw_figures(out, summary, contrasts) if p.suffix == ".png"]
    write_report(
        out,
        summary,
        contrasts,
        options=options,
        failures=failures,
        warnings=plan.warnings,
        figures=drawn,
        sections=sections,
    )
    if write_back:
        from tacdata.phases.writeback import write_back_datasets

        write_back_datasets(plan, out / FRAMES_FILE, contrasts, options=options)
    _write_json(
        out / RUN_FILE,
        {
            "sources": [str(s) for s in sources],
            "options": options.as_dict(),
            "per_task": per_task,
            "sampling": str(sampling),
            "audit": None if audit is None else audit.as_dict(),
            "episodes_planned": len(plan.jobs),
            "episodes_failed": len(failures),
            "warnings": plan.warnings,
        },
    )
    return summary


def expected_drop_fraction(gop: int, lag: int) -> float:
    """Share of candidate frames a keyframe every ``gop`` frames drops at ``lag``: each keyframe
    removes the ``lag + 1`` differences whose window ``[t-k, t]`` holds it."""
    return min(1.0, (lag + 1) / gop)


#: The paper's keyframe interval (frames), against which drop rates are judged.
PAPER_GOP = 120


def _summary_warnings(summary: Summary) -> list[str]:
    """Run-level warnings: too many keyframe drops for the lag, streams without keyframe artifacts."""
    out = []
    for lag, s in sorted((summary.by_lag or {summary.lag: summary}).items()):
        dropped = s.keyframe_dropped_fraction
        expected = expected_drop_fraction(PAPER_GOP, lag)
        if dropped is not None and dropped > max(MAX_DROPPED_FRACTION, 2 * expected):
            out.append(
                f"keyframe-artifact removal dropped {dropped:.1%} of candidate frames at lag {lag} "
                f"(expected about {expected:.1%} at that lag with a keyframe every {PAPER_GOP} frames, as "
                "in the paper); the tactile streams have short GOPs or many scene-cut keyframes, so few "
                "frames are left for the contrasts"
            )
    if summary.intra_only_views:
        out.append(
            f"tactile views {', '.join(summary.intra_only_views)} have every frame a keyframe "
            "(uncompressed or intra-only): there is no inter-frame prediction and so no keyframe "
            "artifact; nothing was dropped for them"
        )
    return out


def write_outputs(
    out: Path,
    outcomes: Iterable[Outcome],
    *,
    plan: Plan,
    options: PhaseOptions,
    progress: Callable[[Outcome], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> tuple[Summary, list[EpisodeContrast], list[EpisodeFailure], list[object]]:
    """Consume outcomes as they arrive: frames to parquet, contrasts kept (at every lag), then
    the summary files. Returns the summary, primary-lag contrasts, failures and audits."""
    contrasts: list[EpisodeContrast] = []
    by_lag: dict[int, list[EpisodeContrast]] = {k: [] for k in options.lags}
    audits: list[object] = []
    failures = list(plan.failures)
    with FramesWriter(out / FRAMES_FILE) as frames:
        for outcome in outcomes:
            if isinstance(outcome, EpisodeFailure):
                failures.append(outcome)
            else:
                frames.write(len(contrasts), outcome)
                contrast = episode_contrast(outcome)
                contrasts.append(contrast)
                for k in options.lags:
                    by_lag[k].append(contrast if k == options.lag else episode_contrast(outcome.at_lag(k)))
                if outcome.audit is not None:
                    audits.append(outcome.audit)
                for message in contrast.warnings():
                    plan.warnings.append(message)
                    if warn is not None:
                        warn(message)
            if progress is not None:
                progress(outcome)
    write_episodes(out / EPISODES_FILE, contrasts)
    summary = replace(
        summarise(contrasts, lag=options.lag),
        sampling=plan.sampling,
        episodes_failed=len(failures),
    )
    summary = replace(
        summary,
        by_lag={k: summary if k == options.lag else summarise(cs, lag=k) for k, cs in by_lag.items()},
    )
    _write_json(out / SUMMARY_FILE, summary.to_dict())
    _write_json(
        out / ERRORS_FILE,
        [{"source": f.source, "episode": f.episode, **_context_of(f.error)} for f in failures],
    )
    return summary, contrasts, failures, audits


def _context_of(error: TacdataError) -> dict[str, str | float | None]:
    """An error's report entry without its episode (the failure's own, which the error may lack)."""
    return {k: v for k, v in error.as_dict().items() if k != "episode"}


def _write_json(path: Path, data: object) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
