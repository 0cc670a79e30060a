"""``tacdata check``: verify a LeRobot dataset and report each defect."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, EXIT_USAGE, fail


def check(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder (local; loaded offline).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    fast: Annotated[bool, typer.Option(help="Count video packets instead of decoding frames.")] = False,
    load: Annotated[
        bool, typer.Option(help="Also open it with LeRobotDataset and decode boundaries.")
    ] = True,
) -> None:
    """Check counts, timestamps, decoded frames, stats and canvas layout.

    Exit 0: no error found; 1: errors found; 2: no dataset tacdata reads (missing folder, no
    LeRobot metadata, or LeRobot v2.x, which the report names LeRobot's converter for).

    Example: tacdata check datasets/plug
    """
    if not dataset.is_dir():
        typer.secho(f"error: dataset folder {dataset} does not exist", err=True, fg=typer.colors.RED)
        raise typer.Exit(EXIT_USAGE)
    from tacdata.dataset import check_dataset
    from tacdata.dataset.meta import read_meta
    from tacdata.errors import TacdataError

    try:  # not a LeRobot dataset at all: bad input (exit 2), as `info` and `view` say
        read_meta(dataset)
    except TacdataError as exc:
        fail(exc)
    report = check_dataset(dataset, decode=not fast, load=load)
    typer.echo(json.dumps(report.to_dict(), indent=1) if as_json else report.to_text())
    if report.convertible:
        raise typer.Exit(EXIT_USAGE)
    if not report.ok:
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata check``."""
    app.command("check")(check)
