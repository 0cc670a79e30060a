"""``tacdata info``: what a dataset holds, without decoding anything."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import fail
from tacdata.errors import TacdataError


def info(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
) -> None:
    """Episodes, frames, tasks, features, canvas layout and per-episode alignment summary.

    Example: tacdata info datasets/plug
    """
    from tacdata.dataset import dataset_info, format_info

    try:
        summary = dataset_info(dataset)
    except TacdataError as exc:
        fail(exc)
    typer.echo(json.dumps(summary, indent=1) if as_json else format_info(summary))


def register(app: typer.Typer) -> None:
    """Attach ``tacdata info``."""
    app.command("info")(info)
