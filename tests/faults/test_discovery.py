"""Discovery: the layout decides the reader, loops and datasets are skipped, bad recordings fail alone."""

from __future__ import annotations

import shutil
from pathlib import Path

from tacdata.ingest import ingest
from tacdata.schema import default_schema, load_schema
from tacdata.sources.discovery import discover


def test_folder_session_with_strays_loops_and_a_dataset_inside(
    tiny_raw: Path, tiny_dataset: Path, tmp_path: Path
) -> None:
    root = tmp_path / "session"
    shutil.copytree(tiny_raw, root)
    episode = sorted(root.glob("*/*/episode_*"))[0]
    (episode / "self").symlink_to(".")  # a loop inside an episode
    (root / "loop").symlink_to(root)  # and one at the top
    (root / "notes.mcap").write_bytes(b"")  # strays that must not pick the reader
    (root / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (root / "dataset").symlink_to(tiny_dataset)  # --out inside the source tree
    staging = root / ".dataset.tacdata-staging" / "episode_0009"
    shutil.copytree(episode, staging, symlinks=True)
    found = discover(root, default_schema())
    assert [r.episode_id for r in found.readers] == [
        p.relative_to(tiny_raw).as_posix() for p in sorted(tiny_raw.glob("*/*/episode_*"))
    ]
    assert not found.failed
    skipped = "\n".join(found.skipped)
    for name in ("notes.mcap", "metadata.yaml", "dataset: a LeRobot dataset", "loop: a link"):
        assert name in skipped


def test_keep_going_over_a_truncated_and_an_empty_mcap(tiny_raw: Path, tmp_path: Path) -> None:
    from tacdata.synth.export_mcap import export_mcap

    exported = tmp_path / "mcap"
    export_mcap(tiny_raw, exported, encoding="ros2")
    files = sorted(exported.rglob("*.mcap"))
    assert len(files) == 3
    data = files[1].read_bytes()
    files[1].write_bytes(data[: len(data) // 3])  # truncated mid-file
    (files[0].parent / "zero.mcap").write_bytes(b"")
    schema = load_schema("flexiv_intac_mcap")
    out = tmp_path / "out"
    result = ingest([exported], schema=schema, out=out, workers=1, keep_going=True)
    written = sorted(w.source_id for w in result.written)
    assert len(written) == 2 and all(files[1].stem not in w for w in written)
    assert len(result.failed) == 2
    assert result.error_report is not None and result.error_report.is_file()
