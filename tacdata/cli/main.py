"""Entry point of the ``tacdata`` command; each command group lives in its own module.

Exit codes: 0 success, 1 the work ran but found problems (bad episodes, failed checks),
2 bad usage or input that stopped the run, 3 an unexpected internal error (a one-line
message and the path of the saved traceback, never a Python traceback on the terminal),
130 / 143 stopped by SIGINT / SIGTERM (cleanly: :mod:`tacdata.interrupt`).
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

import typer

from tacdata import interrupt
from tacdata.cli import synth
from tacdata.cli.common import EXIT_INTERNAL, EXIT_USAGE
from tacdata.errors import TacdataError

#: Where tracebacks of internal errors are saved (``TACDATA_TRACEBACK_DIR`` overrides).
TRACEBACK_DIR_ENV = "TACDATA_TRACEBACK_DIR"


def save_traceback(exc: BaseException) -> Path:
    """Write ``exc``'s traceback (with the command line) to a file and return its path."""
    folder = Path(os.environ.get(TRACEBACK_DIR_ENV) or Path(tempfile.gettempdir()) / "tacdata-tracebacks")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
    text = "".join(traceback.format_exception(exc))
    # backslashreplace: an argument or message with undecodable bytes must not crash the report
    path.write_text(f"command: {' '.join(sys.argv)}\n\n{text}", encoding="utf-8", errors="backslashreplace")
    return path


class _App(typer.Typer):
    """The ``tacdata`` app: an exception no command handled ends with a line, not a traceback."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        interrupt.install()
        try:
            return super().__call__(*args, **kwargs)
        except (SystemExit, KeyboardInterrupt) as exc:
            signum = interrupt.received()
            if signum is None or (isinstance(exc, SystemExit) and exc.code in (0, None)):
                raise
            typer.secho(
                f"stopped by {signal.Signals(signum).name} before the end, cleanly; rerun the same "
                "command to finish (ingest resumes after the episodes it had committed)",
                err=True,
                fg=typer.colors.RED,
            )
            sys.exit(128 + signum)
        except TacdataError as exc:  # a library error a command forgot to catch: still bad input
            typer.secho(f"error: {exc}", err=True, fg=typer.colors.RED)
            sys.exit(EXIT_USAGE)
        except Exception as exc:
            path = save_traceback(exc)
            first = (str(exc).strip().splitlines() or [""])[0][:200]
            first = first.encode("utf-8", "backslashreplace").decode("utf-8")  # undecodable name bytes
            typer.secho(
                f"internal error: {type(exc).__name__}: {first} (a bug in tacdata; traceback saved to "
                f"{path}, please attach it to a report)",
                err=True,
                fg=typer.colors.RED,
            )
            sys.exit(EXIT_INTERNAL)


app = _App(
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
    from tacdata.video.ffmpeg_log import ffmpeg_quiet

    ffmpeg_quiet()  # FFmpeg's own lines would print beside tacdata's one-line errors


def _register_optional() -> None:
    """Attach command modules that exist; each registers itself on ``app``."""
    import importlib

    commands: tuple[str, ...] = ("ingest", "check", "info", "schema", "phases", "view", "inspect", "train")
    commands += ("ray", "pipeline")
    commands += ("open",)  # `tacdata open FILE.rrd`: the native viewer with its ffmpeg
    commands += ("audit",)  # `tacdata audit`: the Q2 diagnostic plus the tactile data audit
    commands += ("export",)  # `tacdata export DATASET --to lerobot-v2.1`: for upstream TacPAC's scripts
    commands += ("torchcodec",)  # `tacdata torchcodec`: LeRobot's default decoder on PyAV's FFmpeg
    commands += ("provenance",)  # `tacdata restore-provenance`: after LeRobot's delete_episodes/split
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
