"""``tacdata pipeline``: run a ready pipeline (a YAML list of tacdata commands)."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_USAGE, fail
from tacdata.errors import TacdataError

pipeline_app = typer.Typer(help="Ready pipelines: YAML lists of tacdata commands (see pipelines/).")


def register(app: typer.Typer) -> None:
    """Attach the ``pipeline`` command group."""
    app.add_typer(pipeline_app, name="pipeline")


def _parse_sets(values: list[str]) -> dict[str, str]:
    out = {}
    for v in values:
        name, sep, value = v.partition("=")
        if not sep or not name:
            raise typer.BadParameter(f"expected NAME=VALUE, got {v!r}")
        out[name] = value
    return out


@pipeline_app.command("run")
def run(
    file: Annotated[Path, typer.Argument(help="Pipeline YAML (e.g. pipelines/flexiv_q2.yaml).")],
    set_: Annotated[
        list[str], typer.Option("--set", help="Override a variable: NAME=VALUE (repeatable).")
    ] = [],  # noqa: B006
    dry_run: Annotated[bool, typer.Option(help="Print the commands without running them.")] = False,
) -> None:
    """Run every step in order; stop at the first step that fails, with its exit code."""
    from tacdata.cli.main import app
    from tacdata.pipeline import load_pipeline

    try:
        pipeline = load_pipeline(file)
        commands = pipeline.commands(_parse_sets(set_))
    except TacdataError as exc:
        fail(exc)
    for i, argv in enumerate(commands, 1):
        typer.echo(f"== {pipeline.name} step {i}/{len(commands)}: tacdata {shlex.join(argv)}")
        if dry_run:
            continue
        try:
            # Outside standalone mode click returns a command's exit code instead of exiting.
            code = app(argv, standalone_mode=False)
        except typer.Exit as exc:
            code = exc.exit_code
        except SystemExit as exc:  # click's own usage errors
            code = exc.code if isinstance(exc.code, int) else EXIT_USAGE
            if code:
                raise typer.Exit(code) from None
        except Exception as exc:  # click.UsageError and friends in non-standalone mode
            typer.secho(f"step {i} ({argv[0]}): {exc}", err=True)
            raise typer.Exit(EXIT_USAGE) from None
        if isinstance(code, int) and code:
            typer.secho(f"step {i} ({argv[0]}) failed with exit code {code}; later steps not run", err=True)
            raise typer.Exit(code)


@pipeline_app.command("show")
def show(file: Annotated[Path, typer.Argument(help="Pipeline YAML.")]) -> None:
    """Print a pipeline's description, variables and commands."""
    from tacdata.pipeline import load_pipeline

    try:
        pipeline = load_pipeline(file)
    except TacdataError as exc:
        fail(exc)
    typer.echo(f"{pipeline.name}: {pipeline.description}")
    for k, v in pipeline.variables.items():
        typer.echo(f"  var {k} = {v}")
    for step in pipeline.steps:
        typer.echo(f"  tacdata {shlex.join([step.command, *step.args])}")
