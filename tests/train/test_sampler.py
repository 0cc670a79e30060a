"""The transition-weighted sampler on phase labels written back by ``tacdata phases``."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tacdata.errors import DatasetError
from tacdata.train import Stage1Dataset, transition_sampler
from tacdata.train.split import TRANSITION


@pytest.mark.slow
def test_sampler_over_weights_written_back_transitions(train_dataset: Path, tmp_path: Path) -> None:
    from tacdata.phases import run_phases

    root = tmp_path / "dataset"
    shutil.copytree(train_dataset, root)
    run_phases([root], tmp_path / "q2", figures=False, write_back=True)
    ds = Stage1Dataset(root, progress=False)
    phase = ds.index.phase
    assert phase is not None and len(phase) == len(ds)
    is_transition = phase[ds.origin_rows] == TRANSITION
    assert 0 < is_transition.mean() < 0.5
    sampler = transition_sampler(ds, transition_weight=5.0, num_samples=3000, seed=1)
    drawn = np.asarray(list(sampler))
    share = is_transition[drawn].mean()
    expected = 5 * is_transition.sum() / (5 * is_transition.sum() + (~is_transition).sum())
    assert abs(share - expected) < 0.05 and share > 2 * is_transition.mean()


def test_sampler_needs_written_back_phases(train_dataset: Path) -> None:
    ds = Stage1Dataset(train_dataset, progress=False)
    with pytest.raises(DatasetError, match="the dataset has no phase labels; run `tacdata phases"):
        transition_sampler(ds)
