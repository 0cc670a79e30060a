"""``tacdata restore-provenance``: write back the per-episode provenance a LeRobot edit dropped."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from tacdata.cli.common import EXIT_FAILED, EXIT_USAGE, fail
from tacdata.errors import TacdataError


def restore_provenance(
    dataset: Annotated[Path, typer.Argument(help="The edited dataset (written in place).")],
    sources: Annotated[
        list[Path] | None,
        typer.Option(
            "--from",
            help="A dataset it was edited from (repeat for a merge of several). Default: the folder "
            "holding DATASET when that is a dataset (lerobot-edit-dataset --root R writes R/NAME).",
        ),
    ] = None,
) -> None:
    """Match each episode that lost its provenance to its source episode by its rows and copy it back.

    LeRobot's delete_episodes and split (and a merge of their results) drop tacdata's
    per-episode provenance; `tacdata check` names the episodes. Exit 0 when every such
    episode got its provenance back, 1 when some match no source episode.

    Example: tacdata restore-provenance datasets/plug_edited --from datasets/plug
    """
    from tacdata.dataset.format import is_dataset
    from tacdata.dataset.provenance import episode_ranges
    from tacdata.dataset.restore import restore_provenance as restore

    if not sources:
        parent = dataset.resolve().parent
        if not is_dataset(parent):
            typer.secho(
                f"error: {parent} is not a dataset; pass the dataset {dataset} was edited from with --from",
                err=True,
                fg=typer.colors.RED,
            )
            raise typer.Exit(EXIT_USAGE)
        typer.echo(f"restoring from {parent}, the dataset holding it (lerobot-edit-dataset's output)")
        sources = [parent]
    try:
        result = restore(dataset, sources)
    except TacdataError as exc:
        fail(exc)
    if not result.restored and not result.unmatched and not result.ambiguous:
        typer.echo("every episode has its provenance; nothing to restore")
        return
    if result.restored:
        typer.echo(f"restored the provenance of episodes {episode_ranges(sorted(result.restored))}")
    if result.ambiguous:
        typer.secho(
            f"episodes {episode_ranges(result.ambiguous)} match source episodes of different provenance; "
            "left without it (pass only the dataset they were edited from)",
            err=True,
        )
    if result.unmatched:
        typer.secho(
            f"episodes {episode_ranges(result.unmatched)} match no source episode with provenance; left "
            "without it (pass the dataset they were edited from)",
            err=True,
        )
    if result.unmatched or result.ambiguous:
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Attach ``tacdata restore-provenance``."""
    app.command("restore-provenance")(restore_provenance)
