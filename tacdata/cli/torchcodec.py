"""``tacdata torchcodec``: LeRobot's default video decoder without system FFmpeg."""

from __future__ import annotations

from typing import Annotated

import typer

from tacdata.cli.common import EXIT_USAGE, fail
from tacdata.errors import TacdataError


def torchcodec(
    install: Annotated[
        bool,
        typer.Option(
            "--install",
            help="Link the libraries and add their folder to LD_LIBRARY_PATH in the venv's bin/activate "
            "(what scripts/bootstrap.sh runs; default: only link and print the export line).",
        ),
    ] = False,
    check: Annotated[
        bool,
        typer.Option(
            "--check/--no-check", help="Load torchcodec in a fresh process to prove it (default on)."
        ),
    ] = True,
) -> None:
    """Make torchcodec (LeRobot's default decoder) load FFmpeg 7 from PyAV's wheel (no system packages).

    Prints the `export LD_LIBRARY_PATH=...` line a shell needs; with --install the venv's activate
    script sets it. Without it tacdata keeps decoding with PyAV (video_backend="pyav").
    """
    from tacdata.video import torchcodec_libs

    try:
        folder = torchcodec_libs.install() if install else torchcodec_libs.link_libs()
    except TacdataError as exc:
        fail(exc, EXIT_USAGE)
    typer.echo(torchcodec_libs.export_line(folder))
    if check:
        loads, why = torchcodec_libs.torchcodec_loads(folder)
        if not loads:
            typer.secho(f"torchcodec still does not load: {why}", err=True, fg=typer.colors.RED)
            raise typer.Exit(1)
        typer.secho("torchcodec loads with these libraries", err=True)


def register(app: typer.Typer) -> None:
    """Add ``tacdata torchcodec`` to the command line."""
    app.command("torchcodec")(torchcodec)
