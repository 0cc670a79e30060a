"""Helpers shared by the command modules: error exit and progress bars."""

from __future__ import annotations

import sys
from typing import NoReturn

import typer
from tqdm import tqdm

from tacdata.errors import TacdataError

__all__ = ["EXIT_FAILED", "EXIT_USAGE", "fail", "progress_bar"]

EXIT_FAILED = 1  # the work ran and found problems
EXIT_USAGE = 2  # bad usage or input stopped the run


def fail(exc: TacdataError, code: int = EXIT_USAGE) -> NoReturn:
    """Print a library error for a person and exit with ``code``."""
    typer.secho(f"error: {exc}", err=True, fg=typer.colors.RED)
    raise typer.Exit(code)


def progress_bar(total: int | None, desc: str, unit: str = "it") -> tqdm:
    """A tqdm bar on stderr; silent when stderr is not a terminal (logs, CI)."""
    return tqdm(
        total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False, disable=None
    )
