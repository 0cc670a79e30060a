"""Fixtures of the phases tests: hand-built episode folders with lossless tactile videos."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from tacdata.video.encode import VideoEncoder, VideoSettings

LEFT = "left_wrist_left_tactile"
RIGHT = "left_wrist_right_tactile"


def lossless(gop: int) -> VideoSettings:
    """Lossless RGB H.264 with keyframes exactly every ``gop`` frames (decoded pixels == input)."""
    return VideoSettings(codec="libx264rgb", pix_fmt="rgb24", crf=0, gop=gop, options={"sc_threshold": "0"})


def write_episode(
    folder: Path,
    *,
    width_mm: Sequence[float],
    views: dict[str, Sequence[np.ndarray]],
    gop: int = 1000,
    fps: int = 30,
    instruction: str = "press the button",
    recorded_fps: float | None = None,
) -> Path:
    """Write one Flexiv-layout episode: gripper width (stored in metres) and tactile videos.

    ``recorded_fps`` spaces the recorded timestamps at another rate than the stated ``fps``
    (a 15 Hz recording labelled 30 Hz)."""
    stamp = recorded_fps or fps
    folder.mkdir(parents=True)
    (folder / "metadata.json").write_text(json.dumps({"language_instruction": instruction, "fps": fps}))
    table = folder / "observation.state.joint_position"
    table.mkdir()
    with (table / "data.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["timestamp_ms", *[f"j{i}" for i in range(1, 8)], "gripper"])
        for i, mm in enumerate(width_mm):
            w.writerow([f"{i * 1000 / stamp:.3f}", *["0.0"] * 7, repr(float(mm) / 1000.0)])
    for name, frames in views.items():
        cam = folder / f"observation.image.{name}"
        cam.mkdir()
        h, wd = frames[0].shape[:2]
        with VideoEncoder(cam / "video.mp4", width=wd, height=h, fps=fps, settings=lossless(gop)) as enc:
            for image in frames:
                enc.write(image)
        with (cam / "timestamps.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["frame_index", "timestamp_ns"])
            for i in range(len(frames)):
                w.writerow([i, int(i * 1_000_000_000 // stamp)])
    return folder


@pytest.fixture
def episode_factory(tmp_path: Path) -> Callable[..., Path]:
    """Build episode folders under a fresh session root: ``factory(name, width_mm=..., views=...)``."""

    def make(name: str = "episode_0000", **kwargs: object) -> Path:
        return write_episode(tmp_path / "session" / name, **kwargs)  # type: ignore[arg-type]

    return make


def flat_frames(values: Sequence[float], shape: tuple[int, int] = (8, 12)) -> list[np.ndarray]:
    """Frames of uniform grey level ``values[t]`` (so ``d_t = |v_t - v_{t-k}|`` exactly)."""
    return [np.full((*shape, 3), int(v), dtype=np.uint8) for v in values]
