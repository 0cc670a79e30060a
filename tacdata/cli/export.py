"""``tacdata export``: a dataset in another layout (LeRobot v2.1, what upstream TacPAC's scripts read)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import fail
from tacdata.errors import TacdataError

FORMATS = ("lerobot-v2.1",)


def export(
    dataset: Annotated[Path, typer.Argument(help="A LeRobot v3.0 dataset with per-view video features.")],
    to: Annotated[str, typer.Option("--to", help="Target layout: lerobot-v2.1 (the only one).")],
    out: Annotated[Path, typer.Option("--out", help="Folder to write; a partial export there resumes.")],
    video_key: Annotated[
        list[str] | None,
        typer.Option(
            "--video-key", help="Camera feature to export (repeat; default every view but the canvas)."
        ),
    ] = None,
) -> None:
    """Export DATASET to LeRobot v2.1 (per-episode parquet and MP4s, JSON-lines metadata); resumable."""
    if to not in FORMATS:
        fail(TacdataError(f"--to {to!r} is not supported; choose one of: {', '.join(FORMATS)}"))
    from tacdata.export import export_v21

    try:
        result = export_v21(
            dataset, out, video_keys=video_key or None, on_episode=lambda e: typer.echo(f"episode {e} done")
        )
    except TacdataError as exc:
        fail(exc)
    typer.echo(
        f"exported {len(result.written)} episodes ({len(result.skipped)} already done) with "
        f"{len(result.video_keys)} cameras to {result.out} (LeRobot v2.1)"
    )


def register(app: typer.Typer) -> None:
    """Attach ``tacdata export`` to the main app."""
    app.command("export")(export)
