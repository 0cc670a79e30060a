"""Fixtures of the source tests: one small synthetic session exported to every format."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from tests.conftest import SMALL

#: Exported formats: name -> (exporter, keyword arguments).
FORMATS: dict[str, tuple[str, dict]] = {
    "mcap_ros2": ("mcap", {"encoding": "ros2"}),
    "mcap_protobuf": ("mcap", {"encoding": "protobuf", "images": "packets"}),
    "mcap_protobuf_mixed": ("mcap", {"encoding": "protobuf", "images": "mixed"}),
    "bag1": ("rosbag", {"ros_version": 1}),
    "bag2_sqlite3": ("rosbag", {"ros_version": 2, "storage": "sqlite3"}),
    "bag2_mcap": ("rosbag", {"ros_version": 2, "storage": "mcap"}),
}


@pytest.fixture(scope="session")
def synth_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two small ``plug`` episodes in the folder layout."""
    from tacdata.synth import SynthConfig, record_session

    root = tmp_path_factory.mktemp("sources session")
    record_session(root, SynthConfig(tasks=("plug",), episodes=2, seed=5, **SMALL), workers=2)
    return root


@pytest.fixture(scope="session")
def export(synth_session: Path, tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """``export(name, split=False, marker="bool")``: the session in a format (cached), its root."""
    from tacdata.synth.export_mcap import export_mcap
    from tacdata.synth.export_rosbag import export_rosbag

    base = tmp_path_factory.mktemp("exported")
    done: dict[tuple, Path] = {}

    def _export(name: str, *, split: bool = False, marker: str = "bool") -> Path:
        key = (name, split, marker)
        if key not in done:
            kind, kwargs = FORMATS[name]
            out = base / f"{name}-{'split-' + marker if split else 'files'}"
            fn = export_mcap if kind == "mcap" else export_rosbag
            fn(synth_session, out, split=split, marker=marker, **kwargs)
            done[key] = out
        return done[key]

    return _export
