"""Tactile copy mode falls back to re-encoding where frames do not map 1:1, and stays loadable."""

from __future__ import annotations

import shutil
from pathlib import Path

import polars as pl

from tacdata.dataset import TacdataDataset, check_dataset
from tacdata.ingest import ingest
from tacdata.schema import default_schema
from tests.ingest.conftest import FULL

TACTILE = "observation.image.left_wrist_left_tactile"


def test_copy_falls_back_and_mixed_codecs_get_their_own_files(plug_session: Path, tmp_path: Path) -> None:
    eps = sorted(plug_session.glob("*/*/episode_*"))[:2]
    src = tmp_path / "src"
    copies = [src / e.name for e in eps]
    for e, c in zip(eps, copies, strict=True):
        shutil.copytree(e, c)
    ts = copies[1] / TACTILE / "timestamps.csv"
    df = pl.read_csv(ts)
    k = 50  # frame 50 now lands on tick 49 too: tick 50 holds, one frame is dropped
    times = df["timestamp_ns"].to_list()
    times[k] = times[k - 1] + 1_000_000
    df.with_columns(pl.Series("timestamp_ns", times)).write_csv(ts)
    out = tmp_path / "mixed"
    result = ingest(copies, schema=default_schema(), out=out, options=FULL, workers=1)
    assert len(result.written) == 2
    assert any("copy mode not possible (frames do not map 1:1" in w for w in result.warnings)
    dataset = TacdataDataset.open(out)
    provenance = [p for p in map(dataset.provenance, dataset.episodes) if p is not None]
    modes = [p.video_modes["observation.images.left_wrist_left_tactile"] for p in provenance]
    assert modes == ["copy", "encode"]
    assert [p.video_modes["observation.images.left_wrist_right_tactile"] for p in provenance] == [
        "copy",
        "copy",
    ]
    report = check_dataset(out)
    assert report.ok, report.to_text()
    files = sorted(
        p.name for p in (out / "videos" / "observation.images.left_wrist_left_tactile").glob("*/*.mp4")
    )
    assert files == ["file-000.mp4", "file-001.mp4"]  # other codec headers: a file of its own
