"""Write-back and append on one dataset: the second writer waits its turn, nothing is lost.

Each command is held at a named point (:mod:`tacdata.faults`) while the other one runs, so
the race is deterministic. Afterwards the dataset loads in LeRobot with every episode, and an
append after the write-back gets the write-back's columns with their documented defaults.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tacdata.dataset.reader import TacdataDataset
from tacdata.errors import DatasetError
from tacdata.ingest import ingest
from tacdata.phases import run_phases
from tacdata.phases.writeback import PHASE_FEATURE
from tacdata.schema import default_schema
from tests.faults.conftest import TINY_DATASET, TINY_DATASET_ARGS, Held


def _episodes(root: Path) -> tuple[int, int]:
    info = json.loads((root / "meta" / "info.json").read_text())
    dataset = TacdataDataset.open(root)
    return info["total_episodes"], len(dataset.episodes) - len(dataset.missing_provenance())


def test_write_back_and_append_take_turns(dataset_copy: Path, tiny_extra: Path, tmp_path: Path) -> None:
    busy = "another tacdata process is writing"
    # 1. write-back holds the lock with its new copy complete; an append is refused meanwhile
    phases = Held(
        ["phases", dataset_copy, "--out", tmp_path / "q2", "--write-back", "--no-figures"],
        {"writeback.commit": "hold"},
        tmp_path / "wb",
    )
    phases.wait_reached("writeback.commit")
    with pytest.raises(DatasetError, match=busy):
        ingest([tiny_extra], schema=default_schema(), out=dataset_copy, options=TINY_DATASET)
    phases.release("writeback.commit")
    assert phases.finish().code == 0
    assert _episodes(dataset_copy) == (3, 3)
    # 2. an append holds the lock before its swap; a write-back is refused meanwhile
    append = Held(
        ["ingest", tiny_extra, "--out", dataset_copy, *TINY_DATASET_ARGS],
        {"ingest.commit": "hold"},
        tmp_path / "in",
    )
    append.wait_reached("ingest.commit")
    with pytest.raises(DatasetError, match=busy):
        run_phases([dataset_copy], tmp_path / "q2 again", write_back=True, figures=False)
    append.release("ingest.commit")
    done = append.finish()
    assert done.code == 0, done
    # 3. the append after the write-back: four episodes, the new one with the default labels
    assert _episodes(dataset_copy) == (4, 4)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset("tacdata/dataset", root=dataset_copy, video_backend="pyav")
    assert dataset.meta.total_episodes == 4
    rows = dataset.hf_dataset.with_format("numpy")
    labels = np.asarray(rows[PHASE_FEATURE]).ravel()
    episode = np.asarray(rows["episode_index"]).ravel()
    assert (labels[episode == 3] == -1).all()
    assert (labels[episode < 3] >= 0).any()  # the analysed episodes kept their phases
