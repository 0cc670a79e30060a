"""Fixtures of the view tests: .rrd files logged from the shared synthetic sessions."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from tacdata.sources import EpisodeReader, open_episodes
from tacdata.view import EpisodeLog, view

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Logged:
    """An episode logged to an .rrd file, with its reader and what was logged."""

    rrd: Path
    reader: EpisodeReader
    log: EpisodeLog


@pytest.fixture(scope="session")
def raw_rrd(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Logged:
    """Episode 0 of the plug session logged with the default settings."""
    out = tmp_path_factory.mktemp("view") / "plug ep0.rrd"
    (log,) = view(plug_session, [0], save=out)
    return Logged(out, next(iter(open_episodes(plug_session))), log)


def read_column(
    rrd: Path | rr.dataframe.Recording, entity: str, component: str
) -> tuple[np.ndarray, pa.Array]:
    """``(frame_index, values)`` of the non-null rows of one component on ``frame_index``."""
    recording = rr.dataframe.load_recording(rrd) if isinstance(rrd, Path) else rrd
    table = recording.view(index="frame_index", contents={entity: [component]}).select().read_all()
    name = f"/{entity.lstrip('/')}:{component}"
    values = table.column(name).combine_chunks()
    keep = values.is_valid()
    index = table.column("frame_index").combine_chunks().filter(keep).to_numpy()
    return index, values.filter(keep)


def read_static(rrd: Path, entity: str, component: str) -> pa.Array:
    """The static value of one component (a one-row list array)."""
    recording = rr.dataframe.load_recording(rrd)
    table = recording.view(index=None, contents={entity: [component]}).select_static().read_all()
    return table.column(f"/{entity.lstrip('/')}:{component}").combine_chunks()


def blobs(values: pa.Array) -> list[bytes]:
    """One bytes object per row of a ``list<list<uint8>>`` blob column (one blob per row)."""
    rows = values.flatten()
    return [rows[i].values.to_numpy(zero_copy_only=False).tobytes() for i in range(len(rows))]


def scalars(values: pa.Array) -> np.ndarray:
    """``(N, K)`` float64 array from a ``list<double>`` scalar column."""
    return np.stack([np.asarray(v.values.to_numpy(zero_copy_only=False)) for v in values])


@dataclass(frozen=True)
class Dataset:
    """A tacdata dataset of the first two plug episodes and the raw episodes it came from."""

    root: Path
    readers: list[EpisodeReader]


@pytest.fixture(scope="session")
def view_dataset(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    """Two plug episodes ingested with per-view features, tactile streams copied (HEVC)."""
    ingest_mod = pytest.importorskip("tacdata.ingest")
    from tacdata.schema import default_schema

    readers = list(open_episodes(plug_session))[:2]
    out = tmp_path_factory.mktemp("view dataset") / "ds"
    ingest_mod.ingest(
        [r.root for r in readers],
        schema=default_schema(),
        out=out,
        view_features=True,
        tactile_mode=ingest_mod.TactileMode.COPY,
        workers=2,
    )
    return Dataset(out, readers)


@pytest.fixture(scope="session")
def mcap_episode(plug_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The plug session exported to MCAP (HEVC tactile packets, mixed image messages): episode 0."""
    from tacdata.synth.export_mcap import export_mcap

    out = tmp_path_factory.mktemp("view mcap")
    files = export_mcap(plug_session, out, images="mixed")
    return files[0]
