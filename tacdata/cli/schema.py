"""``tacdata schema``: validate rig schemas, export the JSON Schema, list and print the shipped ones."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, fail, split_paths
from tacdata.errors import TacdataError

schema_app = typer.Typer(
    help="Rig schemas: check, draft from a recording, export as JSON Schema, list, show the shipped ones.",
    no_args_is_help=True,
)


@schema_app.command("check")
def check(files: Annotated[list[Path], typer.Argument(help="Rig schema YAML files.")]) -> None:
    """Validate rig schema files; errors name the key, what was expected and what was found."""
    from tacdata.schema import load_schema

    bad = 0
    for path in files:
        try:
            s = load_schema(path)
        except TacdataError as exc:
            typer.secho(f"{path}: {exc.message}", err=True, fg=typer.colors.RED)
            bad += 1
            continue
        if s.has_canvas:
            layout = s.canvas_layout
            canvas = f"canvas {layout.height}x{layout.width} with {len(layout.tiles)} tiles"
        else:
            canvas = f"no canvas, {len(s.views)} view features"
        typer.echo(f"{path}: ok ({s.name}, {len(s.streams)} streams, {len(s.features)} features, {canvas})")
    if bad:
        raise typer.Exit(EXIT_FAILED)


@schema_app.command("export")
def export(
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write here instead of stdout.")] = None,
) -> None:
    """Print the JSON Schema of rig schema files (for editors: yaml-language-server)."""
    from tacdata.schema import json_schema

    text = json.dumps(json_schema(), indent=2)
    if out is None:
        typer.echo(text)
    else:
        out.write_text(text + "\n")
        typer.echo(f"wrote {out}")


@schema_app.command("draft")
def draft(
    recording: Annotated[Path, typer.Argument(help="An MCAP file, a ROS 1 bag or a ROS 2 bag folder.")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write here instead of stdout.")] = None,
    name: Annotated[str | None, typer.Option(help="Schema name (default: from the file name).")] = None,
    msg_paths: Annotated[
        str,
        typer.Option(
            help="Folders of ROS message packages for types the bag does not define, separated by "
            "':'; the draft keeps them (source.options.msg_paths, relative to --out)."
        ),
    ] = "",
) -> None:
    """Draft a rig schema from a recording's topics (every guess listed in its header).

    The draft validates and ingests as it is; check its guesses (clock, time sources, features,
    gripper, tactile views) against your rig. Example:
    tacdata schema draft run1.mcap -o my_rig.yaml && tacdata ingest run1.mcap --schema my_rig.yaml --out ds
    """
    from tacdata.inspect import inspect_path
    from tacdata.schema import schema_from_dict
    from tacdata.schema.draft import DraftOptions, draft_schema

    folders = split_paths(msg_paths)
    here = (out.resolve().parent if out is not None else Path.cwd()).resolve()
    written = tuple(os.path.relpath(Path(f).resolve(), here) for f in folders)  # as the schema reads them
    try:
        report = inspect_path(recording, msg_paths=folders)
        drafted = draft_schema(report, name=name, options=DraftOptions(msg_paths=written))
        schema_from_dict(drafted.document)  # a draft that does not validate is tacdata's bug: exit 3
    except TacdataError as exc:
        fail(exc)
    text = drafted.to_yaml()
    if out is None:
        typer.echo(text, nl=False)
        return
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        typer.secho(f"error: cannot write {out}: {exc.strerror}; choose another --out", err=True, fg="red")
        raise typer.Exit(2) from None
    typer.echo(
        f"wrote {out}; check its guesses, then: tacdata ingest {recording} --schema {out} --out DATASET"
    )


@schema_app.command("list")
def list_schemas() -> None:
    """List the shipped schemas; each works by name with `--schema NAME`."""
    from tacdata.schema.catalogue import shipped_schemas

    shipped = shipped_schemas()
    width = max(len(s.name) for s in shipped)
    for s in shipped:
        typer.echo(f"{s.name:<{width}}  {s.description}")


@schema_app.command("show")
def show(
    name: Annotated[str, typer.Argument(help="Shipped schema name (see `tacdata schema list`).")] = (
        "flexiv_intac"
    ),
) -> None:
    """Print a shipped schema's YAML (start your own rig from it)."""
    from tacdata.schema.catalogue import shipped_schema

    try:
        text = shipped_schema(name)
    except TacdataError as exc:
        fail(exc)
    typer.echo(text, nl=False)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata schema``."""
    app.add_typer(schema_app, name="schema")
