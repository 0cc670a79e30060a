"""Training-adapter fixtures: a small dataset made by ``tacdata ingest`` from the plug session."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def train_dataset(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two plug episodes ingested with view features: AV1 canvas (GOP 2), HEVC tactile copies."""
    from tacdata.ingest import TactileMode, ingest
    from tacdata.schema import default_schema
    from tacdata.sources.folder.reader import discover_episodes

    episodes = discover_episodes(plug_session)[:2]
    out = tmp_path_factory.mktemp("train") / "dataset"
    ingest(
        episodes,
        schema=default_schema(),
        out=out,
        view_features=True,
        tactile_mode=TactileMode.COPY,
        workers=2,
    )
    return out


@pytest.fixture(scope="session")
def plain_dataset(train_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same dataset without ``meta/tacdata.json`` (what any LeRobot writer produces)."""
    out = tmp_path_factory.mktemp("plain") / "dataset"
    shutil.copytree(train_dataset, out, ignore=shutil.ignore_patterns("tacdata.json", "tacdata_train"))
    return out
