"""The format owner: ``TacdataDataset`` reads what ingest wrote, where LeRobot's tools keep it."""

from __future__ import annotations

import importlib.metadata
import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tacdata.dataset import TacdataDataset, VideoKind, check_dataset
from tacdata.dataset.format import (
    EPISODES_DIR,
    FEATURE_ENTRY,
    INFO_FILE,
    LEGACY_META_FILE,
    PROVENANCE_COLUMN,
    SOURCE_HASH_COLUMN,
    SOURCE_ID_COLUMN,
)
from tacdata.dataset.reader import episode_rows
from tacdata.errors import DatasetError
from tacdata.ingest import IngestResult
from tacdata.schema import default_schema


def test_reads_layout_videos_episodes_segments_and_provenance(
    full_dataset: tuple[Path, IngestResult],
) -> None:
    out, result = full_dataset
    ds = TacdataDataset.open(out)
    assert ds.is_tacdata and ds.version == "v3.0" and ds.fps == 30
    assert ds.require_layout().to_dict() == default_schema().canvas_layout.to_dict()
    assert ds.canvas_key == "observation.images.canvas"
    assert ds.schema is not None and ds.schema.name == "flexiv_intac"
    kinds = {k: v.kind for k, v in ds.videos.items()}
    assert kinds["observation.images.canvas"] is VideoKind.CANVAS
    assert kinds["observation.images.left_wrist_left_tactile"] is VideoKind.TACTILE
    assert kinds["observation.images.third_view"] is VideoKind.VISUAL
    assert ds.videos["observation.images.canvas"].shape == (256, 640)
    assert [v.source for v in ds.tactile_features()] == [
        "left_wrist_left_tactile",
        "left_wrist_right_tactile",
    ]
    assert [e.index for e in ds.episodes] == [0, 1, 2]
    assert sum(e.length for e in ds.episodes) == result.frames == ds.total_frames
    ep = ds.episode(1)
    assert ep.start == ds.episodes[0].length and ep.task.startswith("Pick up the plug")
    segment = ds.segment(ep, "observation.images.canvas")
    assert segment.path.is_file() and segment.stop_s > segment.start_s > 0
    assert ds.data_path(ep).is_file()
    rows = ds.rows(ep, ["action"])  # the episode's rows alone, in frame order
    assert rows.column_names == ["action"] and rows.num_rows == ep.length
    frames = ds.rows(ep)["frame_index"].to_pylist()
    assert frames == list(range(ep.length))
    with pytest.raises(DatasetError, match=rf"holds {ep.length} rows of the episode but meta/episodes says"):
        episode_rows(ds.data_path(ep), index=ep.index, length=ep.length + 1)  # what phases' workers call
    stored = [ds.data_file_rows(f, ["episode_index"]) for f in ds.data_paths()]  # write-back's row order
    assert all(t.column_names == ["episode_index"] for t in stored)
    assert sorted(i for t in stored for i in t["episode_index"].to_pylist()) == [
        e.index for e in ds.episodes for _ in range(e.length)
    ]
    written = {w.episode_index: w.source_id for w in result.written}
    for e in ds.episodes:
        prov = ds.provenance(e)
        assert prov is not None and prov.source_id == written[e.index]
        assert len(prov.source_hash) == 64 and prov.files and prov.alignment.streams
    assert ds.missing_provenance() == []
    # the facts sit where LeRobot's tools keep them: feature entries and episode columns
    info = json.loads((out / INFO_FILE).read_text())
    assert "layout" in info["features"]["observation.images.canvas"][FEATURE_ENTRY]
    assert SOURCE_HASH_COLUMN in ep.row
    with pytest.raises(
        DatasetError, match=r"episode 7 does not exist; the dataset has 3 episodes \(episode_index 0-2\)"
    ):
        ds.episode(7)


@pytest.mark.external
def test_reads_a_dataset_of_older_tacdata_that_kept_everything_in_tacdata_json(
    full_dataset: tuple[Path, IngestResult], tmp_path: Path
) -> None:
    src, _ = full_dataset
    current = TacdataDataset.open(src)
    assert not (src / LEGACY_META_FILE).exists()  # ingest writes no second copy of the format
    # the older layout, built from a current dataset: no entries in info.json, no provenance
    # columns, everything in meta/tacdata.json
    old = tmp_path / "older dataset"
    shutil.copytree(src, old)
    info = json.loads((old / INFO_FILE).read_text())
    for feature in info["features"].values():
        feature.pop(FEATURE_ENTRY, None)
    (old / INFO_FILE).write_text(json.dumps(info, indent=4))
    for path in (old / EPISODES_DIR).glob("*/*.parquet"):
        table = pq.read_table(path)
        pq.write_table(table.drop_columns([SOURCE_ID_COLUMN, SOURCE_HASH_COLUMN, PROVENANCE_COLUMN]), path)
    layout, schema = current.require_layout(), current.schema
    assert schema is not None
    provenance = [current.provenance(e) for e in current.episodes]
    document = {
        "tacdata_version": "0.3.0",
        "canvas": layout.to_dict(),
        "canvas_key": current.canvas_key,
        "video_features": {k: v.describe() for k, v in current.videos.items()},
        "schema": schema.to_dict(),
        "episodes": [
            {"episode_index": e.index, "length": e.length, **p.to_dict()}
            for e, p in zip(current.episodes, provenance, strict=True)
            if p is not None
        ],
    }
    (old / LEGACY_META_FILE).write_text(json.dumps(document, indent=1))
    ds = TacdataDataset.open(old)
    assert ds.is_tacdata and ds.canvas_key == current.canvas_key
    assert ds.require_layout() == layout and ds.schema == schema
    assert ds.videos == current.videos
    assert [ds.provenance(e) for e in ds.episodes] == provenance and ds.missing_provenance() == []
    report = check_dataset(old, decode=False, load=False)
    assert report.ok and not report.warnings, report.to_text()


def test_v21_dataset_names_lerobots_converter(external: Path) -> None:
    root = external / "lerobot-v21-unitree-g1"
    with pytest.raises(DatasetError, match=r"this is LeRobot v2\.1;") as err:
        TacdataDataset.open(root)
    assert (
        "python -m lerobot.datasets.v30.convert_dataset_v21_to_v30 "
        f"--repo-id=lerobot-v21-unitree-g1 --root={root.resolve().parent} --push-to-hub=false"
    ) in str(err.value)
    assert TacdataDataset.open(root, any_version=True).version == "v2.1"


def test_other_lerobot_version_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    from tacdata.dataset import lerobot

    real = importlib.metadata.version
    monkeypatch.setattr(
        importlib.metadata, "version", lambda name: "0.5.1" if name == "lerobot" else real(name)
    )
    with pytest.raises(DatasetError, match=r"lerobot 0.5.1 is installed, but tacdata .* lerobot 0.4.4"):
        lerobot.check_lerobot_version()


def test_schema_anchors_on_canvas_else_first_video_else_first_numeric() -> None:
    from tacdata.canvas import CanvasLayout
    from tacdata.dataset.features import VideoFeature
    from tacdata.dataset.format import anchor_key
    from tacdata.dataset.writer import dataset_features

    numeric = {"observation.state": {"dtype": "float32", "shape": (8,), "names": None}}
    layout = CanvasLayout.from_dict(default_schema().canvas_layout.to_dict())
    canvas = VideoFeature("observation.images.canvas", VideoKind.CANVAS, "canvas", shape=(256, 640))
    view = VideoFeature("observation.images.wrist", VideoKind.VISUAL, "wrist", shape=(96, 128))
    cases = [
        ([view, canvas], layout, "observation.images.canvas"),
        ([view], None, "observation.images.wrist"),
    ]
    cases.append(([], None, "observation.state"))
    for videos, lay, anchor in cases:
        features = dataset_features(numeric, videos, layout=lay, schema={"name": "rig"})
        assert anchor_key(features) == anchor
        holders = [k for k, f in features.items() if "schema" in f.get(FEATURE_ENTRY, {})]
        assert holders == [anchor]
    with pytest.raises(DatasetError, match="without a layout"):
        dataset_features(numeric, [canvas], layout=None, schema={})


def test_a_damaged_provenance_record_keeps_what_names_the_episode() -> None:
    from tacdata.dataset import EpisodeProvenance, SourceFile

    ids = {SOURCE_ID_COLUMN: "s/episode_0000", SOURCE_HASH_COLUMN: "ab" * 32}
    record = {"files": [{"path": "a.csv", "size": 3, "sha256": "cd"}, 5], "alignment": "lost"}
    prov = EpisodeProvenance.from_columns({**ids, PROVENANCE_COLUMN: json.dumps(record)})
    assert prov is not None and prov.files == [SourceFile("a.csv", 3, "cd")] and not prov.alignment.streams
    for damaged in ("[1]", "{not json", json.dumps({"video_modes": [1], "alignment": {"streams": {"c": 1}}})):
        prov = EpisodeProvenance.from_columns({**ids, PROVENANCE_COLUMN: damaged})
        assert prov is not None and prov.source_id == "s/episode_0000" and prov.files == []
    assert EpisodeProvenance.from_columns({PROVENANCE_COLUMN: "{}"}) is None
