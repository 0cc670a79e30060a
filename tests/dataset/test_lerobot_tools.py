"""A tacdata dataset edited and merged by LeRobot's own tools is still a tacdata dataset.

Each operation runs LeRobot 0.4.4's own code on the shared ingested dataset (``full_dataset``:
canvas, every view, copied tactile streams): ``lerobot-edit-dataset``'s delete_episodes, split,
merge and remove_feature, and ``aggregate_datasets``.
Every result passes ``tacdata check``; phases, audit, view and train run on them. Each
surviving episode's provenance is its source episode's, or (where LeRobot drops it) is named
as lost by check and info and rebuilt by ``tacdata restore-provenance``.
"""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tacdata.audit import run_audit
from tacdata.cli.main import app
from tacdata.dataset import TacdataDataset, VideoKind, check_dataset
from tacdata.dataset.restore import restore_provenance
from tacdata.errors import DatasetError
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


#: Per operation, the source episode of each resulting episode (``full_dataset``'s indices).
ORIGIN = {
    "deleted": [0, 2],
    "split": [0, 1],
    "merged": [2, 0, 1],
    "removed": [0, 1, 2],
    "aggregated": [0, 1, 2, 0, 2],
}
#: Per operation, the resulting episodes whose provenance LeRobot carries (it copies the
#: episode-metadata columns); the others lost it (delete_episodes and split rebuild them).
CARRIED = {"deleted": [], "split": [], "merged": [], "removed": [0, 1, 2], "aggregated": [0, 1, 2]}


def _provenance(ds: TacdataDataset) -> list[dict[str, object] | None]:
    return [p.to_dict() if p is not None else None for p in map(ds.provenance, ds.episodes)]


def test_each_surviving_episode_keeps_or_is_told_to_have_lost_its_source_provenance(
    full_dataset: tuple[Path, IngestResult], edited: dict[str, Path], tmp_path: Path
) -> None:
    original = TacdataDataset.open(full_dataset[0])
    source = _provenance(original)
    assert None not in source
    for name, root in edited.items():
        ds = TacdataDataset.open(root)
        want = [source[i] if k in CARRIED[name] else None for k, i in enumerate(ORIGIN[name])]
        assert _provenance(ds) == want, name  # carried: exactly its source episode's
        lost = [k for k in range(len(want)) if k not in CARRIED[name]]
        loss = ds.provenance_loss()
        assert (list(loss.episodes) if loss else []) == lost, name
        if name == "split":  # split/first: its folder holds no dataset to restore from by default
            assert loss is not None and loss.command.endswith(" --from ORIGINAL")
        warnings = [
            f for f in check_dataset(root, decode=False, load=False).warnings if f.check == "provenance"
        ]
        assert len(warnings) == (1 if lost else 0), name
        # tacdata rebuilds it from the dataset the edit started from, matching episodes by their rows
        copy = tmp_path / name
        shutil.copytree(root, copy)
        result = restore_provenance(copy, [full_dataset[0]])
        assert result.restored == {k: (original.root, ORIGIN[name][k]) for k in lost}, name
        assert not result.unmatched and not result.ambiguous, name
        assert _provenance(TacdataDataset.open(copy)) == [source[i] for i in ORIGIN[name]], name
        report = check_dataset(copy, decode=False, load=name == "merged")  # LeRobot still loads it
        assert report.ok and not [f for f in report.warnings if f.check == "provenance"], report.to_text()


def test_check_and_info_name_the_episodes_and_fields_lost_and_the_cli_restores_them(
    full_dataset: tuple[Path, IngestResult], edited: dict[str, Path], tmp_path: Path
) -> None:
    report = check_dataset(edited["deleted"], decode=False, load=False)
    assert report.ok
    (warning,) = [f for f in report.warnings if f.check == "provenance"]
    lost = "source_id, source_root, source_hash, files, alignment, video_modes, warnings, tacdata_version"
    assert (
        f"2 of 2 episodes (episodes 0-1) lost their provenance: {lost} (their task is kept" in warning.message
    )
    info = runner.invoke(app, ["info", str(edited["deleted"]), "--json"])
    assert info.exit_code == 0, info.output
    summary = json.loads(info.output)
    command = f"tacdata restore-provenance {shlex.quote(str(edited['deleted']))}"  # its folder is the source
    assert command in warning.message and "--from" not in warning.message
    assert summary["provenance_lost"] == {
        "episodes": [0, 1],
        "fields": lost.split(", "),
        "kept": ["task"],
        "command": command,
    }
    task = TacdataDataset.open(full_dataset[0]).episodes[0].task
    assert [(e["provenance"], e["task"]) for e in summary["per_episode"]] == [(False, task), (False, task)]
    # lerobot-edit-dataset --root R wrote R/deleted: R, the dataset it was edited from, is the default
    work = tmp_path / "work"
    shutil.copytree(edited["deleted"].parent, work)
    copy = work / "deleted"
    with pytest.raises(DatasetError, match="no per-episode provenance to give"):
        restore_provenance(copy, [edited["split"]])
    lone = tmp_path / "lone"
    shutil.copytree(copy, lone)
    refused = runner.invoke(app, ["restore-provenance", str(lone)])
    assert refused.exit_code == 2 and "is not a dataset; pass the dataset" in refused.output
    run = runner.invoke(app, ["restore-provenance", str(copy)])
    assert run.exit_code == 0 and "restored the provenance of episodes 0-1" in run.output, run.output
    again = runner.invoke(app, ["restore-provenance", str(copy), "--from", str(full_dataset[0])])
    assert again.exit_code == 0 and "nothing to restore" in again.output
    assert json.loads(runner.invoke(app, ["info", str(copy), "--json"]).output)["provenance_lost"] is None
    assert not [f for f in check_dataset(copy, decode=False, load=False).warnings if f.check == "provenance"]


def test_phases_view_and_train_run_on_edited_datasets(edited: dict[str, Path], tmp_path: Path) -> None:
    phases = runner.invoke(
        app, ["phases", str(edited["deleted"]), "--out", str(tmp_path / "q2"), "--no-figures"]
    )
    assert phases.exit_code == 0, phases.output
    summary = json.loads((tmp_path / "q2" / "summary.json").read_text())
    assert summary["episodes"] == 2
    audit = run_audit([edited["split"]], tmp_path / "audit", figures=False, workers=1)
    assert audit["episodes"] == 2 and audit["exclude_indices"] == "dataset episode_index"
    rrd = tmp_path / "merged.rrd"
    view = runner.invoke(app, ["view", str(edited["merged"]), "--episode", "1", "--save", str(rrd)])
    assert view.exit_code == 0, view.output
    assert rrd.stat().st_size > 0
    geometry = runner.invoke(app, ["train", "geometry", str(edited["aggregated"])])
    assert geometry.exit_code == 0, geometry.output
    assert "left_wrist_left_tactile: 16 tokens per latent frame" in geometry.output
    sample = runner.invoke(app, ["train", "sample", str(edited["removed"]), "--stage", "2", "--upstream"])
    assert sample.exit_code == 0, sample.output
