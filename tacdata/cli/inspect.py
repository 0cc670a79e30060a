"""``tacdata inspect``: list what an MCAP file or ROS bag holds, to write its rig schema."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, fail, split_paths
from tacdata.errors import TacdataError


def inspect(
    path: Annotated[
        Path, typer.Argument(help="MCAP file, ROS 1 .bag, ROS 2 bag folder, or a folder of them.")
    ],
    json_out: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
    gap_factor: Annotated[
        float, typer.Option(help="Report intervals longer than this many median periods as gaps.", min=1.0)
    ] = 3.0,
    max_gaps: Annotated[int, typer.Option(help="Longest gaps listed per topic.", min=0)] = 5,
    decode: Annotated[
        bool, typer.Option(help="Decode each topic's first message (frame size, stamps, defects).")
    ] = True,
    msg_paths: Annotated[
        str,
        typer.Option(
            help="Folders of ROS message packages (<pkg>/msg/<Name>.msg) for types the bag does not "
            "define (Humble .db3 bags), separated by ':'."
        ),
    ] = "",
) -> None:
    """Topics, types, counts, rates, time ranges and gaps of a recording.

    Times are log times in seconds from the file's first message. The stream column says what
    tacdata reads each topic as (camera/tactile video, table columns); use the topic names as
    stream keys in the rig schema. Exit code 1 when a file is damaged or a topic fails to decode.
    Example: tacdata inspect session.mcap --json
    """
    from tacdata.inspect import format_report, inspect_path

    try:
        report = inspect_path(
            path, gap_factor=gap_factor, max_gaps=max_gaps, decode=decode, msg_paths=split_paths(msg_paths)
        )
    except TacdataError as exc:
        fail(exc)
    if json_out:
        typer.echo(json.dumps(report.to_dict(), indent=1))
    else:
        typer.echo(format_report(report))
    if not report.ok:
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``inspect`` to the ``tacdata`` app."""
    app.command("inspect")(inspect)
