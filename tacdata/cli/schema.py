"""``tacdata schema``: validate rig schemas, export the JSON Schema, print the shipped one."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, fail
from tacdata.errors import TacdataError

schema_app = typer.Typer(
    help="Rig schemas: check, export the JSON Schema, show the shipped one.", no_args_is_help=True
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
        layout = s.canvas_layout
        typer.echo(
            f"{path}: ok ({s.name}, {len(s.streams)} streams, {len(s.features)} features, "
            f"canvas {layout.height}x{layout.width} with {len(layout.tiles)} tiles)"
        )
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


@schema_app.command("show")
def show(name: Annotated[str, typer.Argument(help="Shipped schema name.")] = "flexiv_intac") -> None:
    """Print a shipped schema's YAML (start your own rig from it)."""
    from importlib import resources

    from tacdata.errors import SchemaError

    path = resources.files("tacdata").joinpath("data", f"{name}.yaml")
    if not path.is_file():
        fail(SchemaError(f"no shipped schema named {name!r} (shipped: flexiv_intac)"))
    typer.echo(path.read_text(encoding="utf-8"), nl=False)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata schema``."""
    app.add_typer(schema_app, name="schema")
