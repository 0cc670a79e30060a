"""``truncated: recover``: a recording cut mid-write ingests to its last complete control tick.

The cut is a real one (the file's first 60 %, through a chunk), of an MCAP file and of a ROS 1
bag, each without its summary or index. The recovered episode must ingest, pass ``tacdata
check``, load in LeRobot, hold the recording's own rows up to the cut, and say what was cut.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from tacdata.dataset.check import check_dataset
from tacdata.dataset.reader import TacdataDataset
from tacdata.errors import SourceError
from tacdata.ingest import ingest
from tacdata.schema import RigSchema, load_schema, schema_from_dict
from tacdata.sources import open_episodes

SCHEMAS = {"mcap": "flexiv_intac_mcap", "bag1": "flexiv_intac_rosbag"}
RECOVERED = "truncated recording recovered to its last complete control tick"


def _recovering(name: str) -> RigSchema:
    doc = copy.deepcopy(load_schema(name).document)
    doc["source"].setdefault("options", {})["truncated"] = "recover"
    return schema_from_dict(doc)


@pytest.mark.parametrize("fmt", ["mcap", "bag1"])
def test_truncated_recording_recovers_to_its_last_complete_tick(
    fmt: str, tiny_recordings: dict[str, Path], tmp_path: Path
) -> None:
    src = sorted(p for p in tiny_recordings[fmt].rglob("*") if p.suffix in (".mcap", ".bag"))[0]
    data = src.read_bytes()
    cut = tmp_path / "cut" / src.name
    cut.parent.mkdir()
    cut.write_bytes(data[: len(data) * 6 // 10])
    refused = rf"file {cut}: .*truncated.*set the source option truncated: recover"
    with pytest.raises(SourceError, match=refused):
        ingest([cut], schema=load_schema(SCHEMAS[fmt]), out=tmp_path / "refused", workers=1)

    from typer.testing import CliRunner

    from tacdata.cli.main import app

    inspected = CliRunner().invoke(app, ["inspect", str(cut)])  # reports the cut, reads up to it
    defect = "the file does not end with an MCAP footer" if fmt == "mcap" else "the bag has no index"
    assert f"ERROR: truncated: {defect}" in inspected.output, inspected.output

    out = tmp_path / "recovered"
    result = ingest([cut], schema=_recovering(SCHEMAS[fmt]), out=out, workers=1)
    (written,) = result.written
    full = next(iter(open_episodes(src))).read_table("/joint_states")
    assert 30 < written.frames < len(full)  # a real cut, not the whole recording
    (note,) = [w for w in result.warnings if RECOVERED in w]
    assert f"{written.frames} of the" in note and "cut after it:" in note

    report = check_dataset(out)
    assert not report.errors, report.errors
    dataset = TacdataDataset.open(out)
    provenance = dataset.provenance(dataset.episodes[0])
    assert provenance is not None and any(RECOVERED in w for w in provenance.warnings)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    loaded = LeRobotDataset("tacdata/recovered", root=out, video_backend="pyav")
    assert len(loaded) == written.frames
    last = loaded[written.frames - 1]  # the last tick decodes in every video
    assert all(last[key].shape[0] == 3 for key in loaded.meta.video_keys)
    state = np.asarray(loaded.hf_dataset.with_format("numpy")["observation.state"])
    names = [f"position/{j}" for j in ("j1", "j2", "j3", "j4", "j5", "j6", "j7", "gripper")]
    expected = full.matrix(names)[: written.frames].astype(np.float32)
    np.testing.assert_array_equal(state, expected)  # the recording's own rows, up to the cut
    if fmt == "bag1":  # cut inside the index written at close: every chunk is there
        in_index = tmp_path / "in_index.bag"
        in_index.write_bytes(data[:-100])
        (whole,) = open_episodes(in_index, {"truncated": "recover"})
        assert len(whole.read_table("/joint_states")) == len(full)


def test_session_recording_cut_mid_episode_recovers_its_last_episode(tiny_raw: Path, tmp_path: Path) -> None:
    """One MCAP of the whole session split at ``/episode`` markers, the recorder killed in the last."""
    from tacdata.sources.discovery import discover
    from tacdata.synth.export_mcap import export_mcap

    (src,) = export_mcap(tiny_raw, tmp_path / "session", encoding="ros2", split=True, chunk_size=32_768)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(src.read_bytes()[: src.stat().st_size * 9 // 10])
    doc = copy.deepcopy(_recovering("flexiv_intac_mcap").document)
    doc["source"]["episode_marker"] = "/episode"
    readers = discover(cut, schema_from_dict(doc)).readers
    assert len(readers) == 3  # the last one started, never stopped: recovered, not refused
    last = readers[-1]
    note = last.recovery()  # type: ignore[attr-defined]
    assert note is not None and RECOVERED in note
    ticks = int(note.split(": ")[1].split(" of the")[0])
    assert len(last.read_table("/joint_states")) == ticks
    assert len(last.frame_times_ns("/cameras/left_wrist_left_tactile")) == ticks  # type: ignore[arg-type]
    assert all(r.recovery() is None for r in readers[:2])  # type: ignore[attr-defined]
