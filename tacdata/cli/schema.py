"""``tacdata schema``: validate rig schemas, export the JSON Schema, list and print the shipped ones."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, fail
from tacdata.errors import TacdataError

schema_app = typer.Typer(
    help="Rig schemas: check, export the JSON Schema, list and show the shipped ones.", no_args_is_help=True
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
