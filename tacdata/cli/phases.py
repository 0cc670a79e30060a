"""``tacdata phases``: the Q2 contact-transition diagnostic over raw sessions or datasets.

The options and the run shared with ``tacdata audit`` live here once: the ``*Option`` aliases
are the command-line surface, :func:`analysis_kwargs` turns them into
:func:`tacdata.phases.run_phases` keywords and :func:`run_analysis` runs either command with
one progress bar and the same end-of-run line.
"""

from __future__ import annotations

import inspect
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from tacdata.cli.common import EXIT_FAILED, AddressOption, ExecutorOption, choose_executor, fail, progress_bar
from tacdata.errors import TacdataError

SourcesArgument = Annotated[
    list[Path], typer.Argument(help="Raw session roots (folder layout, MCAP, bags) or LeRobot datasets.")
]
OutOption = Annotated[Path, typer.Option("--out", "-o", help="Output folder (created; outputs replaced).")]
SchemaOption = Annotated[
    str | None,
    typer.Option(
        "--schema",
        "-s",
        help="Rig schema YAML or shipped name, for raw sources (default: flexiv_intac); "
        "datasets use the schema stored with them unless this is given.",
    ),
]
LagOption = Annotated[
    str,
    typer.Option(
        help="Frame lag k of c_t, or several from one decode, e.g. 1,5 (the first gives the summary's "
        "keys, all go to by_lag; default 1)."
    ),
]
PerTaskOption = Annotated[
    int | None, typer.Option(help="About N episodes per task, at a fixed stride.", min=1)
]
SamplingOption = Annotated[
    str,
    typer.Option(
        help="How --per-task draws: 'stride' (every max(1, L // N)-th, the paper's) or 'exact' (exactly N; "
        "default stride)."
    ),
]
WorkersOption = Annotated[
    int | None, typer.Option(help="Episodes analysed in parallel (default: one per core).", min=1)
]
MedianOption = Annotated[
    int, typer.Option(help="Running-median width on the gripper width (frames; default 5).")
]
SpeedOption = Annotated[float, typer.Option(help="Movement threshold on finger speed (mm/s; default 10).")]
TravelOption = Annotated[
    float, typer.Option(help="Minimum net travel of a closing/opening movement (mm; default 3).")
]
MinHoldOption = Annotated[int, typer.Option(help="Shortest hold kept (frames; default 15).")]
WindowOption = Annotated[
    int, typer.Option(help="Transition window half width around a hold boundary (frames; default 8).")
]
DropOption = Annotated[
    bool, typer.Option(help="Drop differences into and out of codec keyframes (default on).")
]
ToleranceOption = Annotated[
    float,
    typer.Option(
        help="Warn when tactile views and gripper stream differ in length by more than this (s; default 1)."
    ),
]
RateOption = Annotated[
    str,
    typer.Option(
        help="Control rate of the finger speed: 'auto' (the schema's unless the recorded timestamps "
        "disagree by more than 5%), 'measured' or 'schema' (default auto)."
    ),
]
GripperOption = Annotated[
    str | None,
    typer.Option(
        help="Datasets tacdata did not write: the gripper width feature, FEATURE or FEATURE:NAME "
        "(e.g. observation.state:gripper)."
    ),
]
GripperScaleOption = Annotated[
    float, typer.Option(help="With --gripper: metres per stored unit (default 1; 0.001 for millimetres).")
]
TactileOption = Annotated[
    list[str], typer.Option("--tactile", help="Datasets: a tactile video feature key, repeatable.")
]
FiguresOption = Annotated[bool, typer.Option(help="Draw the figures (PNG and PDF; default on).")]
ThreadsOption = Annotated[
    bool, typer.Option(help="Let each decoder use several threads (off: one core per episode).")
]


def parse_lags(text: str) -> tuple[int, ...]:
    """``"1,5"`` to ``(1, 5)``."""
    try:
        lags = tuple(dict.fromkeys(int(v) for v in text.split(",") if v.strip()))
    except ValueError:
        raise typer.BadParameter(f"--lag expects frames such as 1 or 1,5, got {text!r}") from None
    if not lags:
        raise typer.BadParameter("--lag needs at least one lag")
    return lags


def analysis_kwargs(
    *,
    schema: str | None,
    lag: str,
    per_task: int | None,
    sampling: str,
    workers: int | None,
    median_window: int,
    speed: float,
    travel: float,
    min_hold: int,
    window: int,
    drop_keyframes: bool,
    length_tolerance: float,
    control_rate: str,
    gripper: str | None,
    gripper_scale: float,
    tactile: list[str],
    figures: bool,
    decode_threads: bool,
) -> dict[str, Any]:
    """The :func:`~tacdata.phases.run_phases` keywords of the shared command-line options.

    Raises:
        TacdataError: An option is out of range.
        typer.BadParameter: A choice or list is malformed.
    """
    from tacdata.phases import PhaseOptions
    from tacdata.phases.jobs import DatasetRigOptions
    from tacdata.phases.options import ControlRate
    from tacdata.phases.plan import SamplingRule

    lags = parse_lags(lag)
    try:
        rate, rule = ControlRate(control_rate), SamplingRule(sampling)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    options = PhaseOptions(
        lag=lags[0],
        extra_lags=lags[1:],
        drop_keyframes=drop_keyframes,
        median_window=median_window,
        speed_mm_s=speed,
        travel_mm=travel,
        min_hold_frames=min_hold,
        window_frames=window,
        length_tolerance_s=length_tolerance,
        control_rate=rate,
    )
    rig = (
        DatasetRigOptions(gripper=gripper, gripper_scale_to_m=gripper_scale, tactile=tuple(tactile))
        if gripper or tactile
        else None
    )
    return {
        "options": options,
        "schema": schema,
        "per_task": per_task,
        "sampling": rule,
        "dataset_rig": rig,
        "workers": workers or os.cpu_count() or 1,
        "decode_threads": decode_threads,
        "figures": figures,
    }


def shared_options(values: dict[str, Any]) -> dict[str, Any]:
    """The shared options among a command's parameters (pass the command's ``locals()``)."""
    names = inspect.signature(analysis_kwargs).parameters
    return {name: values[name] for name in names}


def run_analysis(
    run: Callable[..., Any],
    sources: list[Path],
    out: Path,
    kwargs: dict[str, Any],
    *,
    executor: str,
    address: str | None,
    desc: str,
) -> Any:
    """Run ``run(sources, out, **kwargs)`` with a progress bar, warnings on stderr, the chosen
    executor, and a failure line per episode; returns what ``run`` returns."""
    try:
        runner = choose_executor(executor, address, kwargs.get("workers"))
    except TacdataError as exc:
        fail(exc)
    with progress_bar(total=None, desc=desc, unit="ep") as bar:

        def progress(outcome: object) -> None:
            from tacdata.phases.jobs import EpisodeFailure

            if isinstance(outcome, EpisodeFailure):
                bar.write(f"failed: {outcome.source} {outcome.episode}: {outcome.error.message}")
            bar.update(1)

        try:
            return run(
                sources,
                out,
                progress=progress,
                warn=lambda message: typer.secho(f"warning: {message}", err=True, fg=typer.colors.YELLOW),
                on_plan=lambda n: setattr(bar, "total", n),
                executor=runner,
                **kwargs,
            )
        except TacdataError as exc:
            fail(exc)
        finally:
            if runner is not None:
                runner.close()


def summary_line(out: Path) -> tuple[str, bool]:
    """The end-of-run line from ``summary.json`` and whether the run found problems (failed
    episodes, or none analysed)."""
    from tacdata.phases import Summary
    from tacdata.phases.run import SUMMARY_FILE

    summary = Summary.from_dict(json.loads((out / SUMMARY_FILE).read_text(encoding="utf-8")))
    tr = summary.phases["transition"]
    ratio = f"{tr.ratio_mean:.2f}x" if tr.ratio_mean is not None else "n/a"
    extra = f", {summary.episodes_too_short} shorter than the lag" if summary.episodes_too_short else ""
    line = (
        f"{summary.episodes} episodes analysed ({summary.episodes_without_hold} without a hold{extra}, "
        f"{summary.episodes_failed} failed), {summary.frames} frames; transition activity {ratio} the "
        f"episode mean; outputs in {out}"
    )
    return line, bool(summary.episodes_failed) or summary.episodes == 0


def phases(
    sources: SourcesArgument,
    out: OutOption,
    schema: SchemaOption = None,
    lag: LagOption = "1",
    per_task: PerTaskOption = None,
    sampling: SamplingOption = "stride",
    workers: WorkersOption = None,
    median_window: MedianOption = 5,
    speed: SpeedOption = 10.0,
    travel: TravelOption = 3.0,
    min_hold: MinHoldOption = 15,
    window: WindowOption = 8,
    drop_keyframes: DropOption = True,
    length_tolerance: ToleranceOption = 1.0,
    control_rate: RateOption = "auto",
    gripper: GripperOption = None,
    gripper_scale: GripperScaleOption = 1.0,
    tactile: TactileOption = [],  # noqa: B006
    figures: FiguresOption = True,
    write_back: Annotated[
        bool, typer.Option(help="Add per-frame c_t, kept mask and phase labels to each dataset source.")
    ] = False,
    decode_threads: ThreadsOption = False,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
) -> None:
    """Tactile activity by execution phase (TacPAC Q2) from gripper width and tactile video.

    Writes summary.json, episodes.parquet, frames.parquet, report.md, the figures and
    errors.json into OUT. Example: tacdata phases raw/ --out q2 --per-task 60 --lag 1,5
    """
    from tacdata.phases import run_phases

    try:
        kwargs = analysis_kwargs(**shared_options(locals()))
    except TacdataError as exc:
        fail(exc)
    kwargs["write_back"] = write_back
    run_analysis(run_phases, sources, out, kwargs, executor=executor, address=address, desc="phases")
    line, problems = summary_line(out)
    typer.echo(line)
    if problems:
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata phases`` to the main app."""
    app.command("phases")(phases)
