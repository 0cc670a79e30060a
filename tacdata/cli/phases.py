"""``tacdata phases``: the Q2 contact-transition diagnostic over raw sessions or datasets."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, AddressOption, ExecutorOption, choose_executor, fail, progress_bar
from tacdata.errors import TacdataError


def phases(
    sources: Annotated[
        list[Path], typer.Argument(help="Raw session roots (folder layout, MCAP, bags) or LeRobot datasets.")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (created; outputs replaced).")],
    schema: Annotated[
        str | None,
        typer.Option(
            "--schema",
            "-s",
            help="Rig schema YAML or shipped name, for raw sources (default: flexiv_intac); "
            "datasets use the schema stored with them unless this is given.",
        ),
    ] = None,
    lag: Annotated[int, typer.Option(help="Frame lag k of c_t (paper: 1; robustness check: 5).", min=1)] = 1,
    per_task: Annotated[
        int | None, typer.Option(help="About N episodes per task, at a fixed stride.", min=1)
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="Episodes analysed in parallel (default: one per core).", min=1)
    ] = None,
    median_window: Annotated[
        int, typer.Option(help="Running-median width on the gripper width (frames).")
    ] = 5,
    speed: Annotated[float, typer.Option(help="Movement threshold on finger speed (mm/s).")] = 10.0,
    travel: Annotated[
        float, typer.Option(help="Minimum net travel of a closing/opening movement (mm).")
    ] = 3.0,
    min_hold: Annotated[int, typer.Option(help="Shortest hold kept (frames).")] = 15,
    window: Annotated[
        int, typer.Option(help="Transition window half width around a hold boundary (frames).")
    ] = 8,
    drop_keyframes: Annotated[
        bool, typer.Option(help="Drop differences into and out of codec keyframes.")
    ] = True,
    figures: Annotated[bool, typer.Option(help="Draw the figures (PNG and PDF).")] = True,
    write_back: Annotated[
        bool, typer.Option(help="Add per-frame c_t, kept mask and phase labels to each dataset source.")
    ] = False,
    decode_threads: Annotated[
        bool, typer.Option(help="Let each decoder use several threads (off: one core per episode).")
    ] = False,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
) -> None:
    """Tactile activity by execution phase (TacPAC Q2) from gripper width and tactile video.

    Writes summary.json, episodes.parquet, frames.parquet, report.md, the figures and
    errors.json into OUT. Example: tacdata phases raw/ --out q2 --per-task 60
    """
    from tacdata.phases import PhaseOptions, run_phases

    try:
        runner = choose_executor(executor, address, workers)
        options = PhaseOptions(
            lag=lag,
            drop_keyframes=drop_keyframes,
            median_window=median_window,
            speed_mm_s=speed,
            travel_mm=travel,
            min_hold_frames=min_hold,
            window_frames=window,
        )
    except TacdataError as exc:
        fail(exc)
    failed = 0

    with progress_bar(total=None, desc="phases", unit="ep") as bar:

        def progress(outcome: object) -> None:
            nonlocal failed
            from tacdata.phases.jobs import EpisodeFailure

            if isinstance(outcome, EpisodeFailure):
                failed += 1
                bar.write(f"failed: {outcome.source} {outcome.episode}: {outcome.error.message}")
            bar.update(1)

        try:
            summary = run_phases(
                sources,
                out,
                options=options,
                schema=schema,
                per_task=per_task,
                workers=workers or os.cpu_count() or 1,
                decode_threads=decode_threads,
                figures=figures,
                write_back=write_back,
                progress=progress,
                warn=lambda message: typer.secho(f"warning: {message}", err=True, fg=typer.colors.YELLOW),
                on_plan=lambda n: setattr(bar, "total", n),
                executor=runner,
            )
        except TacdataError as exc:
            fail(exc)
        finally:
            if runner is not None:
                runner.close()
    tr = summary.phases["transition"]
    ratio = f"{tr.ratio_mean:.2f}x" if tr.ratio_mean is not None else "n/a"
    typer.echo(
        f"{summary.episodes} episodes analysed ({summary.episodes_without_hold} without a hold, "
        f"{failed} failed), "
        f"{summary.frames} frames; transition activity {ratio} the episode mean; outputs in {out}"
    )
    if failed or summary.episodes == 0:
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata phases`` to the main app."""
    app.command("phases")(phases)
