"""Discovery: the layout decides the reader, loops and datasets are skipped, bad recordings fail alone."""

from __future__ import annotations

import json
import os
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
    (episode.parent / "episode_0099").mkdir()  # an empty copy: was skipped without a word
    staging = root / ".dataset.tacdata-staging" / "episode_0009"
    shutil.copytree(episode, staging, symlinks=True)
    found = discover(root, default_schema())
    assert [r.episode_id for r in found.readers] == [
        p.relative_to(tiny_raw).as_posix() for p in sorted(tiny_raw.glob("*/*/episode_*"))
    ]
    assert not found.failed
    skipped = "\n".join(found.skipped)
    empty = "episode_0099: named like an episode but holds no metadata.json and no observation.* stream"
    for name in ("notes.mcap", "metadata.yaml", "dataset: a LeRobot dataset", "loop: a link", empty):
        assert name in skipped


def test_keep_going_over_a_truncated_and_an_empty_mcap(
    tiny_recordings: dict[str, Path], tmp_path: Path
) -> None:
    exported = tmp_path / "mcap"
    shutil.copytree(tiny_recordings["mcap"], exported)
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


def test_phases_and_view_go_on_past_a_truncated_mcap(
    tiny_recordings: dict[str, Path], tmp_path: Path
) -> None:
    from typer.testing import CliRunner

    from tacdata.cli.main import app

    root = tmp_path / "mcap"
    shutil.copytree(tiny_recordings["mcap"], root)
    files = sorted(root.rglob("*.mcap"))
    bad = files[1]
    bad.write_bytes(bad.read_bytes()[:5000])  # cut inside its first chunk
    ids = [f.relative_to(root).with_suffix("").as_posix() for f in files]
    bad_id = ids[1]
    schema = ["--schema", "flexiv_intac_mcap"]
    runner = CliRunner()

    q2 = tmp_path / "q2"
    done = runner.invoke(
        app, ["phases", str(root), "--out", str(q2), *schema, "--no-figures", "--workers", "1"]
    )
    assert done.exit_code == 1, done.output  # ran, and found a bad episode
    summary = json.loads((q2 / "summary.json").read_text())
    assert (summary["episodes"], summary["episodes_failed"]) == (2, 1)
    (error,) = json.loads((q2 / "errors.json").read_text())
    assert error["episode"] == bad_id and error["file"] == str(bad)
    assert "set the source option truncated: recover" in error["message"]
    assert f"{bad_id}: MCAP file is truncated" in (q2 / "report.md").read_text()

    rrd = tmp_path / "two.rrd"
    shown = runner.invoke(
        app, ["view", str(root), *schema, "--save", str(rrd), "-e", "0", "-e", "1", "--no-phases"]
    )
    assert shown.exit_code == 1, shown.output
    (line,) = [ln for ln in shown.output.splitlines() if ln.startswith("error:")]
    assert f"file {bad}: MCAP file is truncated" in line and "truncated: recover" in line
    viewed = [ln.split(":")[0] for ln in shown.output.splitlines() if " steps, " in ln]
    assert viewed == [
        files[0].relative_to(root).with_suffix("").as_posix(),
        files[2].relative_to(root).with_suffix("").as_posix(),
    ]
    assert rrd.stat().st_size > 0


def test_names_that_are_not_utf8_are_refused_alone(tiny_raw: Path, tmp_path: Path) -> None:
    """A folder named in Latin-1 (bytes Python holds as surrogates) crashed ingest, phases and
    view writing its name into UTF-8 provenance, reports and rerun; now it is a failed episode."""
    from typer.testing import CliRunner

    from tacdata.cli.main import app

    root = tmp_path / "session"
    shutil.copytree(tiny_raw, root)
    victim = sorted(root.glob("*/*/episode_*"))[1]
    latin1 = Path(os.fsdecode(os.fsencode(victim) + b" caf\xe9"))
    victim.rename(latin1)
    found = discover(root, default_schema())
    assert len(found.readers) == 2
    (error,) = found.failed
    assert error.episode == f"{victim.relative_to(root).as_posix()} caf\\xe9"
    assert "episode name is not valid UTF-8" in str(error) and "rename it" in str(error)

    runner = CliRunner()
    q2 = tmp_path / "q2"
    done = runner.invoke(app, ["phases", str(root), "--out", str(q2), "--no-figures", "--workers", "1"])
    assert done.exit_code == 1 and "Traceback" not in done.output, done.output
    assert json.loads((q2 / "summary.json").read_text())["episodes_failed"] == 1
    assert "caf\\xe9: episode name is not valid UTF-8" in (q2 / "report.md").read_text()

    whole = runner.invoke(app, ["ingest", str(latin1), "--out", str(tmp_path / "out")])
    assert whole.exit_code == 2, whole.output
    (line,) = whole.output.strip().splitlines()
    assert line.endswith(
        "caf\\xe9: source path is not valid UTF-8 (odd bytes shown as \\x..); rename it with UTF-8 characters"
    )


def test_a_folder_of_recordings_under_the_folder_layout_names_the_fix(
    tiny_recordings: dict[str, Path], tmp_path: Path
) -> None:
    """The default schema reads episode folders; a folder of MCAP files says which schema to pass."""
    import pytest
    from typer.testing import CliRunner

    from tacdata.cli.main import app
    from tacdata.errors import SourceError

    with pytest.raises(SourceError, match=r"no episode folders, but recordings \(.*\.mcap.*\) that the sch"):
        ingest([tiny_recordings["mcap"]], schema=default_schema(), out=tmp_path / "out")
    for argv in (
        ["phases", str(tiny_recordings["mcap"]), "--out", str(tmp_path / "q2")],
        ["view", str(tiny_recordings["mcap"]), "--save", str(tmp_path / "v.rrd")],
    ):
        result = CliRunner().invoke(app, argv)
        assert result.exit_code == 2, result.output
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert len(lines) == 1 and "pass --schema with layout mcap or rosbag" in lines[0], result.output
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SourceError, match=r"no episodes found: no episode folders, MCAP files or ROS bags"):
        ingest([empty], schema=default_schema(), out=tmp_path / "out2")
