"""``tacdata ingest``: raw rig recordings to a LeRobot v3.0 dataset on the visuo-tactile canvas."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, AddressOption, ExecutorOption, choose_executor, fail, progress_bar
from tacdata.errors import TacdataError
from tacdata.modes import TactileMode


def ingest(
    sources: Annotated[list[Path], typer.Argument(help="Raw session folders, episode folders or files.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder to write or append to.")],
    schema: Annotated[
        str, typer.Option("--schema", "-s", help="Rig schema YAML, or the name of a shipped one.")
    ] = "flexiv_intac",
    workers: Annotated[int | None, typer.Option(help="Episodes staged in parallel (default: cores).")] = None,
    keep_going: Annotated[
        bool, typer.Option("--keep-going", "-k", help="Report bad episodes (JSON) and ingest the rest.")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option(help="Replace an existing dataset instead of appending.")
    ] = False,
    repo_id: Annotated[
        str, typer.Option(help="LeRobot repo_id recorded in the dataset.")
    ] = "tacdata/dataset",
    view_features: Annotated[
        bool, typer.Option(help="Also store each view as observation.images.<view>.")
    ] = False,
    tactile_video: Annotated[
        TactileMode,
        typer.Option(help="Tactile view features: encode, or copy (remux the source where 1:1). (encode)"),
    ] = TactileMode.ENCODE,
    canvas_codec: Annotated[str, typer.Option(help="Canvas encoder.")] = "libsvtav1",
    canvas_crf: Annotated[int, typer.Option(help="Canvas CRF.")] = 30,
    canvas_gop: Annotated[int, typer.Option(help="Canvas keyframe interval (frames).")] = 2,
    view_codec: Annotated[str, typer.Option(help="Visual view feature encoder.")] = "libsvtav1",
    view_crf: Annotated[int, typer.Option(help="Visual view feature CRF.")] = 30,
    view_gop: Annotated[int, typer.Option(help="Visual view feature keyframe interval.")] = 2,
    tactile_codec: Annotated[
        str, typer.Option(help="Tactile view feature encoder (re-encode).")
    ] = "libsvtav1",
    tactile_crf: Annotated[int, typer.Option(help="Tactile view feature CRF.")] = 30,
    tactile_gop: Annotated[int, typer.Option(help="Tactile view feature keyframe interval.")] = 2,
    tolerance_ms: Annotated[
        float | None, typer.Option(help="Frame-to-tick tolerance (default: schema, or half a period).")
    ] = None,
    max_hold: Annotated[int | None, typer.Option(help="Ticks a gap may be held (default: schema).")] = None,
    error_report: Annotated[
        Path | None, typer.Option(help="JSON error report path (default: OUT.errors.json).")
    ] = None,
    commit_every: Annotated[
        float, typer.Option(help="Make new episodes visible at least every S seconds.")
    ] = 60.0,
    decoder_scaling: Annotated[
        bool,
        typer.Option(
            help="Scale views to their tiles while FFmpeg converts them to RGB (fast); "
            "--no-decoder-scaling: full-size RGB, then OpenCV's area resize (default: on)."
        ),
    ] = True,
    executor: ExecutorOption = "local",
    address: AddressOption = None,
) -> None:
    """Ingest raw episodes into one LeRobot v3.0 dataset (appends; skips episodes already in it).

    Example: tacdata ingest raw/ --out datasets/plug --workers 4 --view-features --tactile-video copy
    (on a cluster: add --executor ray --address HEAD:6379, with --out on a filesystem every node shares)
    """
    from tacdata.ingest import IngestOptions, ProgressEvent, ProgressKind
    from tacdata.ingest import ingest as run
    from tacdata.schema import load_schema
    from tacdata.video.encode import VideoSettings

    try:
        runner = choose_executor(executor, address, workers)
        rig = load_schema(schema)
        options = IngestOptions(
            repo_id=repo_id,
            canvas_video=VideoSettings(codec=canvas_codec, crf=canvas_crf, gop=canvas_gop),
            view_features=view_features or tactile_video is TactileMode.COPY,
            visual_video=VideoSettings(codec=view_codec, crf=view_crf, gop=view_gop),
            tactile_video=VideoSettings(codec=tactile_codec, crf=tactile_crf, gop=tactile_gop),
            tactile_mode=tactile_video,
            workers=workers,
            keep_going=keep_going,
            overwrite=overwrite,
            tolerance_s=tolerance_ms / 1000 if tolerance_ms is not None else None,
            max_hold=max_hold,
            commit_every_s=commit_every,
            decoder_scaling=decoder_scaling,
        )
        started = time.monotonic()
        with progress_bar(total=None, desc="ingest", unit="ep") as bar:
            frames = [0]

            def on_progress(e: ProgressEvent) -> None:
                if e.kind is ProgressKind.PLANNED:
                    bar.reset(total=e.episodes)
                elif e.kind is ProgressKind.FRAMES:
                    frames[0] += e.frames
                    bar.set_postfix_str(f"{frames[0] / max(1e-6, time.monotonic() - started):.0f} frames/s")
                elif e.kind is ProgressKind.EPISODE:
                    bar.update(1)

            result = run(
                sources,
                schema=rig,
                out=out,
                options=options,
                progress=on_progress,
                error_report=error_report,
                executor=runner,
            )
        if runner is not None:
            runner.close()
    except TacdataError as exc:
        fail(exc)
    for w in result.warnings:
        typer.secho(f"warning: {w}", err=True, fg=typer.colors.YELLOW)
    typer.echo(
        f"wrote {len(result.written)} episodes ({result.frames} frames) to {out} in {result.seconds:.1f} s "
        f"({result.frames_per_s:.0f} frames/s); skipped {len(result.skipped)} already ingested"
    )
    if result.failed:
        for error in result.failed:
            typer.secho(f"failed: {error}", err=True, fg=typer.colors.RED)
        typer.echo(f"{len(result.failed)} episode(s) failed; report: {result.error_report}")
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata ingest``."""
    app.command("ingest")(ingest)
