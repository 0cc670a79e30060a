"""The real rerun viewer on the demo's recordings: every video plays, the plots span the episode.

The viewer runs under Xvfb with Mesa's software Vulkan (lavapipe), started exactly as
``tacdata open`` starts it (its ffmpeg on ``PATH``, nothing else installed), in a fresh home
folder, once per recording. Screenshots are taken with the ffmpeg the viewer gets (x11grab)
and saved beside the test's recordings (the path is printed; ``TACDATA_SCREENSHOT_DIR``
copies them somewhere pytest does not prune) so a person can look at them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
import rerun as rr
from scipy import ndimage

from tacdata.sources import EpisodeReader
from tacdata.sources.base import StreamKind
from tacdata.view import view
from tacdata.view.phases import PHASE_COLORS
from tacdata.view.viewer import rerun_executable, viewer_env

from .conftest import Dataset, Logged, read_column

WIDTH, HEIGHT = 1600, 1000
#: The video panels sit in the top 2/5 of the screen (the blueprint's row shares).
TOP = int(HEIGHT * 0.45)
_ICD_DIRS = (Path("/usr/share/vulkan/icd.d"), Path("/etc/vulkan/icd.d"))
#: Mean absolute difference (0-255) between a panel, scaled to the source size, and the
#: best source frame: the viewer's own YUV conversion and filtering stay well under it, an
#: error banner, a blank or a wrong video do not.
MAX_MAD = 18.0
#: Panels are grabbed at one instant while the viewer plays: their frames are that close.
MAX_FRAME_SPREAD = 12
#: Source frames within this of a panel's best difference are equally good matches for it.
TIE_MAD = 0.5


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    """An Xvfb display (1600x1000) with software Vulkan; skips where they are not installed."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb mesa-vulkan-drivers; .ci/run does)")
    if not any(d.glob("lvp_icd*.json") for d in _ICD_DIRS if d.is_dir()):
        pytest.skip("Mesa's software Vulkan (lavapipe) is not installed (Debian: mesa-vulkan-drivers)")
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", f"{WIDTH}x{HEIGHT}x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    number = b""
    try:  # Xvfb writes the number, then a newline: closing before the newline kills it
        while not number.endswith(b"\n") and (chunk := os.read(read, 32)):
            number += chunk
    finally:
        os.close(read)
    number = number.strip()
    if not number:
        server.kill()
        pytest.skip("Xvfb did not start")
    try:
        yield f":{number.decode()}"
    finally:
        server.terminate()
        server.wait(10)


@dataclass(frozen=True)
class Shot:
    """A screenshot of the viewer and the viewer's log."""

    image: np.ndarray  # (HEIGHT, WIDTH, 3) uint8 RGB
    path: Path
    log: str


def test_raw_recording_plays_every_video_and_spans_the_episode(
    display: str, raw_rrd: Logged, tmp_path_factory: pytest.TempPathFactory
) -> None:
    shot = _screenshot(display, raw_rrd.rrd, tmp_path_factory.mktemp("screenshots") / "raw.png", 5)
    _assert_videos_play(shot, raw_rrd.reader, [v.entity for v in raw_rrd.log.videos])
    _assert_phase_strip_spans_the_episode(shot, raw_rrd.rrd, raw_rrd.log.frames)


def test_dataset_recording_plays_every_video_and_spans_the_episode(
    display: str, view_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory
) -> None:
    out = tmp_path_factory.mktemp("screenshots")
    (log,) = view(view_dataset.root, [1], save=out / "dataset_ep1.rrd")
    views = [v.entity for v in log.videos if v.entity != "canvas"]
    assert {v.method.value for v in log.videos} == {"stream", "asset"}  # HEVC packets and AV1 MP4s
    shot = _screenshot(display, out / "dataset_ep1.rrd", out / "dataset_ep1.png", len(views))
    _assert_videos_play(shot, view_dataset.readers[1], views)
    _assert_phase_strip_spans_the_episode(shot, out / "dataset_ep1.rrd", log.frames)


def _screenshot(display: str, rrd: Path, png: Path, panels: int, timeout_s: float = 60.0) -> Shot:
    """Open ``rrd`` as ``tacdata open`` does, wait for ``panels`` video images, grab the screen."""
    home = png.parent / f"home-{png.stem}"
    env = viewer_env()
    env.update(
        DISPLAY=display,
        HOME=str(home),
        XDG_CONFIG_HOME=str(home / ".config"),
        XDG_DATA_HOME=str(home / ".local/share"),
        XDG_CACHE_HOME=str(home / ".cache"),
        XDG_RUNTIME_DIR=str(home / "run"),
        WAYLAND_DISPLAY="",
        RUST_LOG="warn",
    )
    (home / "run").mkdir(parents=True, mode=0o700)
    log_path = png.with_suffix(".log")
    with log_path.open("w") as log:
        viewer = subprocess.Popen([str(rerun_executable()), str(rrd)], env=env, stdout=log, stderr=log)
    try:
        deadline = time.monotonic() + timeout_s
        image = _grab(display)
        while time.monotonic() < deadline and viewer.poll() is None:
            if len(_video_boxes(image)) >= panels and _phase_rows(image):
                time.sleep(1.5)  # let every panel decode past its first frame
                image = _grab(display)
                break
            time.sleep(1.0)
            image = _grab(display)
    finally:
        viewer.terminate()
        try:
            viewer.wait(10)
        except subprocess.TimeoutExpired:
            viewer.kill()
    cv2.imwrite(str(png), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if keep := os.environ.get("TACDATA_SCREENSHOT_DIR"):  # pytest prunes old tmp folders
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy2(png, Path(keep) / png.name)
    print(f"screenshot: {png}")
    return Shot(image, png, log_path.read_text(errors="replace"))


def _grab(display: str) -> np.ndarray:
    """The whole X screen as RGB, through ffmpeg's x11grab (the ffmpeg tacdata gives the viewer)."""
    import imageio_ffmpeg

    done = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-f", "x11grab",
         "-video_size", f"{WIDTH}x{HEIGHT}", "-i", display, "-frames:v", "1",
         "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        timeout=30,
    )  # fmt: skip
    assert done.returncode == 0, f"x11grab of {display} failed: {done.stderr.decode(errors='replace')}"
    return np.frombuffer(done.stdout, dtype=np.uint8).reshape(HEIGHT, WIDTH, 3)


def _video_boxes(image: np.ndarray) -> list[tuple[int, int, int, int]]:
    """``(y0, y1, x0, x1)`` of each large, filled bright area in the top row: the video images.

    A loading spinner or a banner's text is bright too, but fills little of its bounding box.
    """
    bright = image[:TOP].max(axis=2) > 60
    labels, _ = ndimage.label(bright)
    boxes = []
    for i, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        h, w = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if h >= 40 and w >= 40 and (labels[sl] == i).mean() > 0.6:
            boxes.append((sl[0].start, sl[0].stop, sl[1].start, sl[1].stop))
    return boxes


def _assert_videos_play(shot: Shot, reader: EpisodeReader, entities: list[str]) -> None:
    for banner in ("Failed to decode", "Couldn't find an installation of the FFmpeg"):
        assert banner not in shot.log, f"the viewer reports a decode error ({banner}); see {shot.path}"
    boxes = _video_boxes(shot.image)
    assert len(boxes) >= len(entities), (
        f"{len(boxes)} video images on screen for {len(entities)} videos ({entities}); see {shot.path}"
    )
    shown = {e.split("/", 1)[1] for e in entities}
    streams = [s.name for s in reader.streams() if s.kind is not StreamKind.TABLE and s.name in shown]
    assert len(streams) == len(entities), f"source videos {streams} for panels {entities}"
    matched = {name: _best_match(shot.image, boxes, reader, name) for name in streams}
    for name, (mad, box, frame, _, _) in matched.items():
        y0, y1, x0, x1 = boxes[box]
        panel = shot.image[y0:y1, x0:x1].astype(np.float64)
        assert panel.std() > 12, f"{name}: its panel is flat (std {panel.std():.1f}); see {shot.path}"
        assert mad < MAX_MAD, (
            f"{name}: the panel at x={x0}-{x1}, y={y0}-{y1} differs from every source frame "
            f"(best: frame {frame}, mean abs difference {mad:.1f}); see {shot.path}"
        )
    assert len({m[1] for m in matched.values()}) == len(matched), "two videos matched one panel"
    # one instant must fit every panel: the latest first-possible frame is close to the
    # earliest last-possible one
    spans = {name: (m[3], m[4]) for name, m in matched.items()}
    assert max(lo for lo, _ in spans.values()) - min(hi for _, hi in spans.values()) <= MAX_FRAME_SPREAD, (
        f"panels show frames {spans} (first..last equally good match) at one instant; see {shot.path}"
    )


def _best_match(
    image: np.ndarray, boxes: list[tuple[int, int, int, int]], reader: EpisodeReader, stream: str
) -> tuple[float, int, int, int, int]:
    """``(mean abs difference, box, frame, first, last)`` of the source frame and panel that agree
    best; ``first..last`` spans the frames the panel cannot be told apart from (within
    ``TIE_MAD`` of the best), since a tactile gel at rest looks the same for seconds."""
    scores: dict[int, list[tuple[int, float]]] = {}
    crops: list[np.ndarray | None] = [None] * len(boxes)
    for frame in reader.iter_frames(stream):
        h, w = frame.image.shape[:2]
        source = frame.image.astype(np.int16)
        for i, (y0, y1, x0, x1) in enumerate(boxes):
            if abs((x1 - x0) / (y1 - y0) - w / h) > 0.08 * w / h:
                continue  # a panel of another aspect ratio
            crop = crops[i]
            if crop is None or crop.shape[:2] != (h, w):
                crop = cv2.resize(image[y0:y1, x0:x1], (w, h), interpolation=cv2.INTER_AREA).astype(np.int16)
                crops[i] = crop
            scores.setdefault(i, []).append((frame.index, float(np.abs(crop - source).mean())))
    if not scores:
        return (float("inf"), -1, -1, -1, -1)
    box = min(scores, key=lambda i: min(m for _, m in scores[i]))
    frame, mad = min(scores[box], key=lambda fm: fm[1])
    ties = [f for f, m in scores[box] if m <= mad + TIE_MAD]
    return (mad, box, frame, min(ties), max(ties))


def _phase_rows(image: np.ndarray) -> dict[str, list[tuple[int, int]]]:
    """``{label: [(first x, last x), ...]}``: each phase's runs of strip markers, left to right."""
    below = image[TOP:, : int(WIDTH * 0.62)].astype(np.int16)
    found = {}
    for label, color in PHASE_COLORS.items():
        mask = np.abs(below - np.asarray(color, dtype=np.int16)).max(axis=2) <= 14
        counts = mask.sum(axis=1)
        row = int(counts.argmax())
        if counts[row] < 20:
            continue
        xs = np.flatnonzero(ndimage.binary_closing(mask[row], structure=np.ones(5)))
        runs = np.split(xs, np.flatnonzero(np.diff(xs) > 1) + 1)
        found[label] = [(int(r[0]), int(r[-1])) for r in runs if len(r) >= 4]
    return found


def _assert_phase_strip_spans_the_episode(shot: Shot, rrd: Path, frames: int) -> None:
    """Each phase's marker runs sit where its frames are on an axis spanning the whole episode."""
    drawn = _phase_rows(shot.image)
    logged = {c.entity_path for c in rr.dataframe.load_recording(rrd).schema().component_columns()}
    points = []
    for label, pixel_runs in drawn.items():
        if f"/plots/phase/{label}" not in logged:
            continue  # a colour that is not a logged phase (gray "none" looks like grid lines)
        index, _ = read_column(rrd, f"plots/phase/{label}", "Scalars:scalars")
        frame_runs = np.split(index, np.flatnonzero(np.diff(index) > 1) + 1)
        if len(frame_runs) != len(pixel_runs):
            continue  # runs a few frames apart merge on screen: no one-to-one pairing
        for run, (x0, x1) in zip(frame_runs, pixel_runs, strict=True):
            points += [(float(run[0]), float(x0)), (float(run[-1]), float(x1))]
    assert len(points) >= 4, f"phase strip not found (colours of {sorted(drawn)}); see {shot.path}"
    f, x = np.asarray(points).T
    slope, offset = np.polyfit(f, x, 1)
    residual = np.abs(offset + slope * f - x).max()
    span = slope * (frames - 1)
    assert span > 0.5 * WIDTH * 0.6, (
        f"the phase strip's {frames} frames span {span:.0f} px of a ~{WIDTH * 0.6:.0f} px plot: "
        f"its time axis does not show the episode; see {shot.path}"
    )
    assert residual < 0.02 * span, f"phase runs are {residual:.0f} px off a linear time axis; see {shot.path}"
