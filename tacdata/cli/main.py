"""Entry point of the ``tacdata`` command; each command group lives in its own module.

Exit codes: 0 success, 1 the work ran but found problems (bad episodes, failed checks),
2 bad usage or input that stopped the run.
"""

from __future__ import annotations

import typer

from tacdata.cli import synth

app = typer.Typer(
    name="tacdata",
    help=(
        "Teleop recordings with vision-based tactile sensors -> LeRobot v3.0 visuo-tactile "
        "datasets, the TacPAC Q2 contact-transition diagnostic, rerun views and training."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.command("synth")(synth.synth)


@app.callback()
def _main(
    version: bool = typer.Option(False, "--version", help="Print the tacdata version and exit."),
) -> None:
    """tacdata: ingest, analyse, view and train on visuo-tactile teleop data."""
    if version:
        from tacdata import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


def _register_optional() -> None:
    """Attach command modules that exist; each registers itself on ``app``."""
    import importlib

    commands = ("ingest", "check", "info", "schema", "phases", "view", "inspect", "train", "ray", "pipeline")
    commands += ("open",)  # `tacdata open FILE.rrd`: the native viewer with its ffmpeg
    for name in commands:
        try:
            module = importlib.import_module(f"tacdata.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"tacdata.cli.{name}":
                continue
            raise
        module.register(app)


_register_optional()


if __name__ == "__main__":
    app()
