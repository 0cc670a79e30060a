"""``tacdata view``: look at episodes of a raw session or a dataset in rerun."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer
from tqdm import tqdm

from tacdata.cli.common import EXIT_FAILED, EXIT_USAGE, fail, progress_bar
from tacdata.errors import TacdataError
from tacdata.modes import HevcMode, VideoChoice


def view(
    source: Annotated[
        Path,
        typer.Argument(help="A raw session (folder, MCAP, bag) or a dataset written by `tacdata ingest`."),
    ],
    episode: Annotated[
        list[int] | None,
        typer.Option(
            "--episode",
            "-e",
            help="Episode index, repeatable (raw: discovery order; dataset: episode_index). Default: 0.",
        ),
    ] = None,
    save: Annotated[
        Path | None, typer.Option("--save", help="Write an .rrd file instead of opening a viewer.")
    ] = None,
    serve: Annotated[
        bool, typer.Option("--serve", help="Serve over gRPC and a web viewer (Ctrl-C to stop).")
    ] = False,
    video: Annotated[
        VideoChoice,
        typer.Option(help="Video method: auto, stream (packets), asset (MP4) or image (decoded). (auto)"),
    ] = VideoChoice.AUTO,
    phases: Annotated[
        bool, typer.Option("--phases/--no-phases", help="Log tactile activity c_t and the phases.")
    ] = True,
    schema: Annotated[
        Path | None,
        typer.Option(
            "--schema",
            help="Rig schema YAML of a raw source (default: the shipped Flexiv folder schema; "
            "datasets use their own).",
        ),
    ] = None,
    hevc: Annotated[
        HevcMode,
        typer.Option(
            help="HEVC videos: keep (the native viewer plays them), av1 (re-encode for web viewers; "
            "most browsers cannot decode HEVC) or auto (av1 with --serve, else keep)."
        ),
    ] = HevcMode.AUTO,
    plot_window: Annotated[
        float | None,
        typer.Option(
            help="Seconds of every plot shown around the time cursor (default: the whole episode).",
            min=0.1,
        ),
    ] = None,
    grpc_port: Annotated[int, typer.Option(help="gRPC port of the spawned or served viewer.")] = 9876,
    web_port: Annotated[int, typer.Option(help="Web viewer port (--serve).")] = 9090,
) -> None:
    """Show episodes in rerun: cameras, tactile sensors, gripper, joints, c_t and phases on one screen.

    Without --save or --serve a native viewer is spawned. Examples:
    tacdata view raw --episode 0 --episode 3;  tacdata view dataset --save ep0.rrd && tacdata open ep0.rrd
    """
    from tacdata.view import view as run_view

    if save is not None and serve:
        raise typer.BadParameter("choose one of --save and --serve")
    prefer = video.method
    episodes = list(episode) if episode else None
    unreadable: list[TacdataError] = []
    try:
        rig = None
        if schema is not None:
            from tacdata.schema import load_schema

            rig = load_schema(schema)
        with progress_bar(total=len(episodes or [0]), desc="view", unit="ep") as bar:
            logs = run_view(
                source,
                episodes,
                save=save,
                serve=serve,
                spawn=save is None and not serve,
                prefer=prefer,
                phases=phases,
                schema=rig,
                grpc_port=grpc_port,
                web_port=web_port,
                progress=lambda _: _advance(bar),
                hevc=hevc,
                plot_window=plot_window,
                on_unreadable=lambda exc: _unreadable(exc, unreadable),
            )
    except TacdataError as exc:
        fail(exc, EXIT_USAGE)
    for log in logs:
        methods = sorted({v.method.value for v in log.videos})
        typer.echo(
            f"{log.episode}: {log.frames} steps, {len(log.videos)} videos ({', '.join(methods) or 'none'}), "
            f"{len(log.series)} series"
        )
        for note in log.notes:
            typer.echo(f"  {note}")
    if save is not None:
        typer.echo(f"wrote {save}; open it with: tacdata open {save}")
    elif serve:
        typer.echo(f"serving: web viewer http://localhost:{web_port}, gRPC port {grpc_port}; Ctrl-C to stop")
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    if unreadable or any(log.unshown for log in logs):
        raise typer.Exit(EXIT_FAILED)


def _unreadable(exc: TacdataError, seen: list[TacdataError]) -> None:
    """A recording of the session that does not open: one line, and the run goes on without it."""
    seen.append(exc)
    typer.secho(
        f"error: {exc} (not viewed; the episode indices count the recordings that open)",
        err=True,
        fg=typer.colors.RED,
    )


def _advance(bar: tqdm[Any]) -> None:
    bar.update(1)


def register(app: typer.Typer) -> None:
    """Add ``tacdata view`` to the command line."""
    app.command("view")(view)
