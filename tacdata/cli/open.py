"""``tacdata open``: the native rerun viewer on ``.rrd`` files, with everything it needs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_USAGE, fail
from tacdata.errors import TacdataError


def open_files(
    files: Annotated[list[Path], typer.Argument(help="Recordings written by `tacdata view --save`.")],
) -> None:
    """Open .rrd recordings in the native rerun viewer, videos included (tacdata open demo/view_raw_ep0.rrd).

    The viewer decodes H.264/H.265 with an ffmpeg on its PATH: imageio-ffmpeg's, unless PATH has one.
    """
    from tacdata.view.viewer import open_recording

    try:
        code = open_recording(files)
    except TacdataError as exc:
        fail(exc, EXIT_USAGE)
    raise typer.Exit(code)


def register(app: typer.Typer) -> None:
    """Add ``tacdata open`` to the command line."""
    app.command("open")(open_files)
