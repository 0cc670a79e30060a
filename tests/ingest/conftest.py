"""Datasets ingested once per session from the synthetic sessions, and episode copies to break."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tacdata.ingest import IngestOptions, IngestResult, TactileMode, ingest
from tacdata.schema import default_schema
from tacdata.video.encode import VideoSettings

#: Options of the main fixture: every view as its own feature, tactile views remuxed (copy).
FULL = IngestOptions(
    view_features=True,
    tactile_mode=TactileMode.COPY,
    tactile_video=VideoSettings(codec="libx265", gop=120, crf=28),
    workers=2,
)


def build_full_dataset(
    plug_session: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, IngestResult]:
    """The three ``plug`` episodes with canvas, view features and copied tactile streams.

    The session fixture ``full_dataset`` (tests/conftest.py) calls this once for every area.
    """
    out = tmp_path_factory.mktemp("ingested") / "plug dataset"
    result = ingest([plug_session], schema=default_schema(), out=out, options=FULL)
    return out, result


@pytest.fixture
def episode_copy(plug_session: Path, tmp_path: Path) -> Path:
    """A private copy of the first ``plug`` episode, free to corrupt."""
    src = sorted(plug_session.glob("*/*/episode_*"))[0]
    dst = tmp_path / "raw copy" / src.name
    shutil.copytree(src, dst)
    return dst
