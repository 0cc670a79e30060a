"""Helpers shared by the command modules: error exit and progress bars."""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer
from tqdm import tqdm

from tacdata.errors import TacdataError

if TYPE_CHECKING:
    from tacdata.executor import Executor

__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERNAL",
    "EXIT_USAGE",
    "AddressOption",
    "ExecutorOption",
    "choose_executor",
    "fail",
    "progress_bar",
    "tick",
]

EXIT_FAILED = 1  # the work ran and found problems
EXIT_USAGE = 2  # bad usage or input stopped the run
EXIT_INTERNAL = 3  # an unexpected internal error (a bug): one line and a saved traceback


def split_paths(text: str) -> tuple[str, ...]:
    """Folders given as one option, separated like ``PATH`` (``a:b``)."""
    return tuple(p for p in text.split(os.pathsep) if p)


def fail(exc: TacdataError, code: int = EXIT_USAGE) -> NoReturn:
    """Print a library error for a person and exit with ``code``."""
    typer.secho(f"error: {exc}", err=True, fg=typer.colors.RED)
    raise typer.Exit(code)


def tick(bar: tqdm[Any]) -> None:
    """One step of ``bar`` (a progress callback that returns nothing)."""
    bar.update(1)


def progress_bar(total: int | None, desc: str, unit: str = "it") -> tqdm[Any]:
    """A tqdm bar on stderr; silent when stderr is not a terminal (logs, CI)."""
    return tqdm(
        total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False, disable=None
    )


#: ``--executor`` of the commands that map work over episodes (ingest, phases).
ExecutorOption = Annotated[
    str, typer.Option(help="Where episodes run: 'local' (--workers processes) or 'ray' (a Ray cluster).")
]
#: ``--address`` of those commands.
AddressOption = Annotated[
    str | None,
    typer.Option(
        help="Ray cluster to join with --executor ray (HOST:PORT or auto; default: start one here)."
    ),
]


def choose_executor(executor: str, address: str | None, workers: int | None) -> Executor | None:
    """The executor named on the command line; ``None`` keeps the command's own local pool."""
    if executor == "local" and not address:
        return None
    from tacdata.executor import make_executor

    return make_executor(executor, address=address, workers=workers)
