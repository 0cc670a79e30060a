"""Run the Q2 diagnostic over many episodes and write every output into one folder.

Episodes are independent: each is one call of :func:`analyse_job` (in-process, in a process
pool with ``workers > 1``, or as a Ray task), and the results reduce into one summary.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import partial
from pathlib import Path

from tacdata.errors import TacdataError
from tacdata.executor import Executor, LocalExecutor
from tacdata.phases.contrasts import EpisodeContrast, Summary, episode_contrast, summarise
from tacdata.phases.episode import EpisodeAnalysis, analyse_episode
from tacdata.phases.jobs import EpisodeFailure, EpisodeJob, Plan
from tacdata.phases.options import PhaseOptions
from tacdata.phases.plan import plan_sources
from tacdata.phases.report import write_report
from tacdata.phases.tables import EPISODES_FILE, FRAMES_FILE, FramesWriter, write_episodes
from tacdata.schema import RigSchema

__all__ = ["Outcome", "analyse_job", "iter_outcomes", "run_phases", "write_outputs"]

SUMMARY_FILE = "summary.json"
ERRORS_FILE = "errors.json"
RUN_FILE = "run.json"
#: Warn when keyframe-artifact removal drops more than this fraction of candidate frames.
MAX_DROPPED_FRACTION = 0.10

#: What one episode yields: its analysis, or why it failed.
Outcome = EpisodeAnalysis | EpisodeFailure


def analyse_job(job: EpisodeJob, options: PhaseOptions, decode_threads: bool = False) -> Outcome:
    """Analyse one planned episode; a library error becomes an :class:`EpisodeFailure`."""
    try:
        return analyse_episode(
            job.reader,
            options=options,
            gripper=job.rig.gripper,
            tactile_streams=list(job.rig.tactile_streams),
            fps=job.rig.fps,
            task=job.task,
            source=job.source,
            decode_threads=decode_threads,
        )
    except TacdataError as exc:
        return EpisodeFailure.of(job.source, job.episode, exc)


def iter_outcomes(
    jobs: Sequence[EpisodeJob],
    *,
    options: PhaseOptions,
    workers: int = 1,
    decode_threads: bool = False,
    executor: Executor | None = None,
) -> Iterator[Outcome]:
    """Analyse jobs in order through ``executor`` (``None``: ``workers`` at a time on this
    machine, this process and ``workers - 1`` others)."""
    runner = executor or LocalExecutor(workers)
    yield from runner.map(partial(analyse_job, options=options, decode_threads=decode_threads), jobs)


def run_phases(
    sources: Sequence[str | Path],
    out_dir: str | Path,
    *,
    options: PhaseOptions | None = None,
    schema: RigSchema | str | Path | None = None,
    per_task: int | None = None,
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
        workers: Episodes analysed in parallel, one process each.
        decode_threads: Let each decoder use several threads.
        figures: Also draw the figures.
        write_back: Add per-frame ``c_t``, kept mask and phase labels to each dataset source.
        progress: Called with each episode's outcome as it finishes.
        warn: Called with each warning (GOP too short, canvas only, ...).
        on_plan: Called with the number of episodes to analyse, before the first one starts.
        executor: Where episodes are analysed (:mod:`tacdata.executor`, e.g. a Ray cluster);
            ``None``: ``workers`` local processes.

    Raises:
        TacdataError: A source cannot be opened or the schema is invalid.
    """
    options = options or PhaseOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = plan_sources(sources, schema=schema, per_task=per_task)
    for message in plan.warnings:
        if warn is not None:
            warn(message)
    if on_plan is not None:
        on_plan(len(plan.jobs))
    outcomes = iter_outcomes(
        plan.jobs, options=options, workers=workers, decode_threads=decode_threads, executor=executor
    )
    summary, contrasts, failures = write_outputs(out, outcomes, plan=plan, options=options, progress=progress)
    dropped = summary.keyframe_dropped_fraction
    if dropped is not None and dropped > MAX_DROPPED_FRACTION:
        message = (
            f"keyframe-artifact removal dropped {dropped:.1%} of candidate frames (the paper: 1.7% with a "
            "keyframe every 120 frames); the tactile streams have short GOPs or many scene-cut "
            "keyframes, so few frames are left for the contrasts"
        )
        plan.warnings.append(message)
        if warn is not None:
            warn(message)
    drawn: list[str] = []
    if figures:
        from tacdata.phases.figures import draw_figures

        drawn = [p.name for p in draw_figures(out, summary, contrasts) if p.suffix == ".png"]
    write_report(
        out, summary, contrasts, options=options, failures=failures, warnings=plan.warnings, figures=drawn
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
            "episodes_planned": len(plan.jobs),
            "episodes_failed": len(failures),
            "warnings": plan.warnings,
        },
    )
    return summary


def write_outputs(
    out: Path,
    outcomes: Iterable[Outcome],
    *,
    plan: Plan,
    options: PhaseOptions,
    progress: Callable[[Outcome], None] | None = None,
) -> tuple[Summary, list[EpisodeContrast], list[EpisodeFailure]]:
    """Consume outcomes as they arrive: frames to parquet, contrasts kept, then the summary files."""
    contrasts: list[EpisodeContrast] = []
    failures = list(plan.failures)
    with FramesWriter(out / FRAMES_FILE) as frames:
        for outcome in outcomes:
            if isinstance(outcome, EpisodeFailure):
                failures.append(outcome)
            else:
                frames.write(len(contrasts), outcome)
                contrasts.append(episode_contrast(outcome))
            if progress is not None:
                progress(outcome)
    write_episodes(out / EPISODES_FILE, contrasts)
    summary = summarise(contrasts, lag=options.lag)
    _write_json(out / SUMMARY_FILE, summary.to_dict())
    _write_json(
        out / ERRORS_FILE,
        [{"source": f.source, "episode": f.episode, **_context_of(f.error)} for f in failures],
    )
    return summary, contrasts, failures


def _context_of(error: TacdataError) -> dict[str, str | float | None]:
    """An error's report entry without its episode (the failure's own, which the error may lack)."""
    return {k: v for k, v in error.as_dict().items() if k != "episode"}


def _write_json(path: Path, data: object) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
