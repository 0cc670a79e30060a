"""End to end: the same session ingested from folder, MCAP and bags gives the same dataset.

Numeric data (parquet) must be identical; canvas frames equal where the source pixels are the
folder's (raw images, remuxed packets) and within JPEG tolerance where a camera went through JPEG.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import av
import numpy as np
import pyarrow.parquet as pq
import pytest

from tacdata.dataset import TacdataDataset
from tacdata.dataset.format import FEATURE_ENTRY
from tacdata.schema import default_schema, load_schema
from tests.conftest import REPO

pytestmark = pytest.mark.slow

SCHEMAS = REPO / "schemas"
#: Format -> (schema file, whether a camera on the canvas went through JPEG).
CASES = {
    "mcap_protobuf": ("flexiv_intac_mcap.yaml", False),
    "mcap_ros2": ("flexiv_intac_mcap.yaml", True),
    "bag1": ("flexiv_intac_rosbag.yaml", True),
    "bag2_sqlite3": ("flexiv_intac_rosbag.yaml", True),
}


def _ingest(sources: list[Path], schema_file: str | None, out: Path) -> Path:
    from tacdata.ingest import ingest

    schema = default_schema() if schema_file is None else load_schema(SCHEMAS / schema_file)
    result = ingest(sources, schema=schema, out=out, workers=1)
    assert result.ok, result.failed
    return out


def _data(root: Path) -> dict[str, np.ndarray]:
    table = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    return {c: np.asarray(table.column(c).to_pylist()) for c in table.column_names}


def _canvas(root: Path) -> list[np.ndarray]:
    (path,) = (root / "videos" / "observation.images.canvas").rglob("*.mp4")
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])]


def _first(root: Path, suffix: str) -> Path:
    if suffix == "dir":
        return sorted(p.parent for p in root.rglob("metadata.yaml"))[0]
    return sorted(root.rglob(f"*{suffix}"))[0]


@pytest.fixture(scope="module")
def folder_dataset(synth_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    episode = sorted(p for p in synth_session.rglob("episode_*") if p.is_dir())[0]
    return _ingest([episode], None, tmp_path_factory.mktemp("ds") / "folder")


@pytest.mark.parametrize("fmt", sorted(CASES))
def test_same_dataset_from_every_format(
    fmt: str, folder_dataset: Path, export: Callable[..., Path], tmp_path: Path
) -> None:
    schema_file, jpeg = CASES[fmt]
    suffix = {"bag1": ".bag", "bag2_sqlite3": "dir"}.get(fmt, ".mcap")
    out = _ingest([_first(export(fmt), suffix)], schema_file, tmp_path / fmt)
    ref, got = _data(folder_dataset), _data(out)
    assert set(got) == set(ref)
    for column, values in ref.items():
        assert np.array_equal(got[column], values), column
    info_ref = json.loads((folder_dataset / "meta" / "info.json").read_text())
    info = json.loads((out / "meta" / "info.json").read_text())
    # the same features, but each with its own rig schema (its source section differs)
    for features in (info["features"], info_ref["features"]):
        features["observation.images.canvas"][FEATURE_ENTRY].pop("schema")
    assert info["features"] == info_ref["features"]
    assert (
        pq.read_table(out / "meta" / "tasks.parquet").to_pydict()
        == pq.read_table(folder_dataset / "meta" / "tasks.parquet").to_pydict()
    )
    frames_ref, frames = _canvas(folder_dataset), _canvas(out)
    assert len(frames) == len(frames_ref) == len(ref["frame_index"])
    worst = max(
        float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())
        for a, b in zip(frames_ref, frames, strict=True)
    )
    assert worst < (3.0 if jpeg else 1e-9), worst


def test_split_recording_ingested_as_episodes(
    synth_session: Path, export: Callable[..., Path], tmp_path: Path
) -> None:
    import yaml

    doc = yaml.safe_load((SCHEMAS / "flexiv_intac_mcap.yaml").read_text())
    doc["source"]["episode_marker"] = "/episode"
    schema_file = tmp_path / "split.yaml"
    schema_file.write_text(yaml.safe_dump(doc))
    out = _ingest([export("mcap_protobuf", split=True)], str(schema_file), tmp_path / "split")
    folder = _ingest([synth_session], None, tmp_path / "folder")
    ref, got = _data(folder), _data(out)
    for column in ("observation.state", "action", "episode_index", "frame_index"):
        assert np.array_equal(got[column], ref[column]), column


@pytest.mark.external
def test_real_rosbag2_mcap_ingested(external: Path, tmp_path: Path) -> None:
    """rerun's ``ros2 bag record`` file with the schema written for it from ``tacdata inspect``."""
    from tacdata.dataset.check import check_dataset

    out = _ingest(
        [external / "rerun/rosbag2_2025_09_10-13_03_56_0.mcap"], "rerun_rosbag2.yaml", tmp_path / "rr"
    )
    data = _data(out)
    assert len(data["frame_index"]) == 15
    assert data["observation.state"].shape == (15, 4)
    report = check_dataset(out)
    assert not report.errors, report.errors


def test_phases_same_from_mcap_and_folder(
    synth_session: Path, export: Callable[..., Path], tmp_path: Path
) -> None:
    """``tacdata phases`` on the MCAP export reports exactly what it reports on the folder session."""
    from typer.testing import CliRunner

    from tacdata.cli.main import app

    runner = CliRunner()
    summaries = []
    for name, src, schema in (
        ("folder", synth_session, []),
        ("mcap", export("mcap_protobuf"), ["--schema", str(SCHEMAS / "flexiv_intac_mcap.yaml")]),
    ):
        result = runner.invoke(app, ["phases", str(src), "--out", str(tmp_path / name), *schema])
        assert result.exit_code == 0, result.output
        summaries.append(json.loads((tmp_path / name / "summary.json").read_text()))
    assert summaries[0] == summaries[1]


def test_tactile_copy_from_video_packets_keeps_the_source_bitstream(
    export: Callable[..., Path], synth_session: Path, tmp_path: Path
) -> None:
    """H.265 packets recorded in MCAP are muxed into the dataset without re-encoding."""
    from tacdata.ingest import ingest
    from tacdata.ingest.options import TactileMode

    src = _first(export("mcap_protobuf_mixed"), ".mcap")
    out = tmp_path / "copied"
    result = ingest(
        [src],
        schema=load_schema(SCHEMAS / "flexiv_intac_mcap.yaml"),
        out=out,
        workers=1,
        view_features=True,
        tactile_mode=TactileMode.COPY,
    )
    assert result.ok, result.failed
    key = "observation.images.left_wrist_left_tactile"
    assert TacdataDataset.open(out).videos[key].mode is TactileMode.COPY
    (stored,) = (out / "videos" / key).rglob("*.mp4")
    episode = sorted(p for p in synth_session.rglob("episode_*") if p.is_dir())[0]
    raw = episode / "observation.image.left_wrist_left_tactile" / "video.mp4"
    with av.open(str(stored)) as a, av.open(str(raw)) as b:
        assert a.streams.video[0].codec_context.name == "hevc"
        got = [(f.key_frame, f.to_ndarray(format="rgb24")) for f in a.decode(video=0)]
        want = [(f.key_frame, f.to_ndarray(format="rgb24")) for f in b.decode(video=0)]
    # The same HEVC stream (keyframes and codec artifacts kept), not a re-encode.
    assert [k for k, _ in got] == [k for k, _ in want]
    assert len(got) == len(want) and all(
        np.array_equal(x, y) for (_, x), (_, y) in zip(got, want, strict=True)
    )


def test_stream_field_selects_one_message_field(export: Callable[..., Path], tmp_path: Path) -> None:
    """``field: position`` on the JointState stream reads only positions (columns by joint name)."""
    import yaml

    from tacdata.errors import SourceError
    from tacdata.ingest import ingest

    doc = yaml.safe_load((SCHEMAS / "flexiv_intac_mcap.yaml").read_text().replace("position/", ""))
    doc["streams"]["joint_position"]["field"] = "position"
    (tmp_path / "field.yaml").write_text(yaml.safe_dump(doc))
    src = _first(export("mcap_ros2"), ".mcap")
    ref = _ingest([src], "flexiv_intac_mcap.yaml", tmp_path / "ref")
    got = _ingest([src], str(tmp_path / "field.yaml"), tmp_path / "field")
    assert np.array_equal(_data(got)["observation.state"], _data(ref)["observation.state"])
    doc["streams"]["joint_position"]["field"] = "effort"  # the recording has no efforts
    (tmp_path / "effort.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(SourceError, match="no column of field 'effort'"):
        ingest([src], schema=load_schema(tmp_path / "effort.yaml"), out=tmp_path / "bad", workers=1)
    assert not (tmp_path / "bad" / "meta" / "info.json").exists()
