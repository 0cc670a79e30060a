"""Shared fixtures: synthetic sessions from tacdata's own recorder, and the external data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

REPO = Path(__file__).resolve().parents[1]
EXTERNAL = REPO.parent / "shared" / "external"

#: Small sizes keep the suite fast on 2 cores while exercising the real codecs.
SMALL = {"rgb_size": (96, 128), "tactile_size": (120, 160)}


@pytest.fixture(scope="session")
def external() -> Path:
    """``../shared/external`` (real third-party recordings); skips when absent."""
    if not EXTERNAL.is_dir():
        pytest.skip(f"third-party recordings not found at {EXTERNAL} (they ship beside the repo in CI)")
    return EXTERNAL


@pytest.fixture(scope="session")
def raw_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One small episode of each of the five task presets, in the Flexiv folder layout."""
    from tacdata.synth import PRESETS, SynthConfig, record_session

    root = tmp_path_factory.mktemp("raw session")  # a space on purpose: paths with spaces must work
    record_session(root, SynthConfig(tasks=tuple(PRESETS), episodes=1, seed=7, **SMALL), workers=2)
    return root


@pytest.fixture(scope="session")
def plug_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three small ``plug`` episodes."""
    from tacdata.synth import SynthConfig, record_session

    root = tmp_path_factory.mktemp("plug")
    record_session(root, SynthConfig(tasks=("plug",), episodes=3, seed=3, **SMALL), workers=2)
    return root


@pytest.fixture(scope="session")
def full_dataset(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """``plug_session`` ingested with every view feature and copied tactile streams: ``(root, result)``."""
    from tests.ingest.conftest import build_full_dataset

    return build_full_dataset(plug_session, tmp_path_factory)
