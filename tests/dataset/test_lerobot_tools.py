"""A tacdata dataset edited and merged by LeRobot's own tools is still a tacdata dataset.

Each operation runs LeRobot 0.4.4's own code on the shared ingested dataset (``full_dataset``:
canvas, every view, copied tactile streams): ``lerobot-edit-dataset``'s delete_episodes, split,
merge and remove_feature, and ``aggregate_datasets``.
Every result passes ``tacdata check``; phases, view and train run on them.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tacdata.cli.main import app
from tacdata.dataset import TacdataDataset, VideoKind, check_dataset
from tacdata.ingest import IngestResult

runner = CliRunner()
REMOVED = "observation.images.third_view"


@pytest.fixture(scope="module")
def edited(
    full_dataset: tuple[Path, IngestResult], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Path]:
    """``full_dataset`` through each LeRobot operation: name -> resulting dataset root."""
    from lerobot.datasets.aggregate import aggregate_datasets
    from lerobot.datasets.dataset_tools import merge_datasets, remove_feature, split_dataset
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.scripts.lerobot_edit_dataset import (
        DeleteEpisodesConfig,
        EditDatasetConfig,
        handle_delete_episodes,
    )

    src, _ = full_dataset
    base = tmp_path_factory.mktemp("edited")
    # lerobot-edit-dataset --root R --new_repo_id deleted --operation.type delete_episodes (0.4.4
    # loads the dataset at R and writes R/deleted; its in-place mode does not work with --root)
    work = base / "work"
    shutil.copytree(src, work)
    handle_delete_episodes(
        EditDatasetConfig(
            repo_id="t/work",
            root=str(work),
            new_repo_id="deleted",
            operation=DeleteEpisodesConfig(episode_indices=[1]),
        )
    )
    deleted = work / "deleted"
    source = LeRobotDataset("t/src", root=src, video_backend="pyav")
    parts = split_dataset(source, {"first": [0, 1], "last": [2]}, output_dir=base / "split")
    merge_datasets([parts["last"], parts["first"]], "t/merged", output_dir=base / "merged")
    remove_feature(source, REMOVED, output_dir=base / "removed", repo_id="t/removed")
    aggregate_datasets(
        ["t/src", "t/deleted"], "t/aggregated", roots=[src, deleted], aggr_root=base / "aggregated"
    )
    return {
        "deleted": deleted,
        "split": base / "split" / "first",
        "merged": base / "merged",
        "removed": base / "removed",
        "aggregated": base / "aggregated",
    }


def test_layout_and_descriptions_survive_every_operation_and_check_passes(
    full_dataset: tuple[Path, IngestResult], edited: dict[str, Path]
) -> None:
    original = TacdataDataset.open(full_dataset[0])
    lengths = [e.length for e in original.episodes]
    expected = {
        "deleted": [lengths[0], lengths[2]],
        "split": lengths[:2],
        "merged": [lengths[2], *lengths[:2]],
        "removed": lengths,
        "aggregated": [*lengths, lengths[0], lengths[2]],
    }
    for name, root in edited.items():
        assert not (root / "meta" / "tacdata.json").exists(), name  # LeRobot's tools do not copy it
        ds = TacdataDataset.open(root)
        assert ds.is_tacdata and ds.canvas_key == original.canvas_key, name
        assert ds.require_layout() == original.require_layout(), name
        assert ds.schema == original.schema, name
        kinds = {k: v.kind for k, v in ds.videos.items()}
        assert kinds == {k: v.kind for k, v in original.videos.items() if name != "removed" or k != REMOVED}
        assert [e.length for e in ds.episodes] == expected[name], name
        report = check_dataset(root, decode=False)
        assert report.ok, f"{name}: {report.to_text()}"
    removed = TacdataDataset.open(edited["removed"])
    assert (
        REMOVED not in removed.videos and removed.videos["observation.images.canvas"].kind is VideoKind.CANVAS
    )


def test_provenance_kept_where_lerobot_copies_episode_columns_and_named_where_lost(
    full_dataset: tuple[Path, IngestResult], edited: dict[str, Path]
) -> None:
    original = TacdataDataset.open(full_dataset[0])
    ids = [p.source_id for p in map(original.provenance, original.episodes) if p is not None]
    removed = TacdataDataset.open(edited["removed"])
    assert [removed.provenance(e).source_id for e in removed.episodes] == ids  # type: ignore[union-attr]
    aggregated = TacdataDataset.open(edited["aggregated"])
    kept = [aggregated.provenance(e) for e in aggregated.episodes]
    assert [p.source_id for p in kept[:3] if p is not None] == ids
    assert aggregated.missing_provenance() == [3, 4]  # the deleted copy had already lost it
    deleted = TacdataDataset.open(edited["deleted"])
    assert deleted.missing_provenance() == [0, 1]
    report = check_dataset(edited["deleted"], decode=False, load=False)
    (warning,) = [f for f in report.warnings if f.check == "provenance"]
    assert "2 of 2 episodes have no provenance" in warning.message and "episodes 0-1" in warning.message
    info = runner.invoke(app, ["info", str(edited["deleted"]), "--json"])
    assert info.exit_code == 0, info.output
    assert [e["provenance"] for e in json.loads(info.output)["per_episode"]] == [False, False]


def test_phases_view_and_train_run_on_edited_datasets(edited: dict[str, Path], tmp_path: Path) -> None:
    phases = runner.invoke(
        app, ["phases", str(edited["deleted"]), "--out", str(tmp_path / "q2"), "--no-figures"]
    )
    assert phases.exit_code == 0, phases.output
    summary = json.loads((tmp_path / "q2" / "summary.json").read_text())
    assert summary["episodes"] == 2
    rrd = tmp_path / "merged.rrd"
    view = runner.invoke(app, ["view", str(edited["merged"]), "--episode", "1", "--save", str(rrd)])
    assert view.exit_code == 0, view.output
    assert rrd.stat().st_size > 0
    geometry = runner.invoke(app, ["train", "geometry", str(edited["aggregated"])])
    assert geometry.exit_code == 0, geometry.output
    assert "left_wrist_left_tactile: 16 tokens per latent frame" in geometry.output
    sample = runner.invoke(app, ["train", "sample", str(edited["removed"]), "--stage", "2", "--upstream"])
    assert sample.exit_code == 0, sample.output
