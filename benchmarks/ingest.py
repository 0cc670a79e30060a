"""tacdata ingest vs LeRobot's recording paths and a plain decode-tile-encode loop, same run.

Records 3 synthetic ``plug`` episodes (480x640 cameras and tactile sensors, 1,135 frames),
then times, on the same machine in the same run, writing the 256x640 canvas (libsvtav1,
crf 30, GOP 2) of every control tick:

* ``plain``: one PyAV loop that decodes the four canvas views, tiles and encodes;
* ``lerobot``: LeRobot 0.4.4's default path, ``add_frame`` (PNG per frame) + ``save_episode``;
* ``lerobot-streaming``: the same with ``streaming_encoding=True``;
* ``tacdata``: ``tacdata.ingest.ingest`` (workers 1, and one per core);

the plain loop and both LeRobot paths twice: tiling as a script does (RGB at full size, then
an OpenCV area resize) and tiling as tacdata does (FFmpeg scales to the tile while converting
to RGB), so the LeRobot ratios can be read with or without tacdata's tiling advantage;

checks every dataset's decoded frame count equals its rows, and prints ratios. Then it
measures the tactile encode time with ``--tactile-video copy`` against re-encoding, and the
peak memory of ingesting one long episode (default 10 minutes, 18,000 frames) in a fresh
process. Usage: ``.venv/bin/python benchmarks/ingest.py [--keep DIR] [--minutes 10] [--quick]``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("SVT_LOG", "1")


def _record(session: Path, size: tuple[int, int]) -> None:
    from tacdata.synth import SynthConfig, record_session

    if (session / "ground_truth.json").exists():
        return
    print(f"recording 3 plug episodes at {size[1]}x{size[0]} into {session} ...", flush=True)
    config = SynthConfig(tasks=("plug",), episodes=3, seed=3, rgb_size=size, tactile_size=size)
    record_session(session, config, workers=2)


def _canvas_frames(ep: Path, *, scaled: bool) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A plain PyAV loop over one episode: four decoders in lock-step (FFmpeg's own frame
    threading, no prefetch threads), RGB frames tiled with ``tacdata.canvas.compose``.

    ``scaled=False`` converts each frame to RGB at full size and resizes it with OpenCV (what a
    script does); ``scaled=True`` lets FFmpeg's scaler produce the tile's size during the RGB
    conversion, the trick tacdata uses, so the loop is a lower bound for tacdata's own work.

    Yields ``(canvas, state, action)`` per control tick; a camera that dropped frames ends
    early and holds its last frame.
    """
    import av
    import polars as pl

    from tacdata.canvas import compose
    from tacdata.schema import default_schema
    from tacdata.video.scale import frame_to_array

    layout = default_schema().canvas_layout
    table = pl.read_csv(ep / "observation.state.joint_position" / "data.csv")
    state = table.select([*(f"j{i}" for i in range(1, 8)), "gripper"]).to_numpy().astype(np.float32)
    n = len(state)
    containers = {
        t.source: av.open(str(ep / f"observation.image.{t.source}" / "video.mp4")) for t in layout.tiles
    }
    decoders = {}
    for name, c in containers.items():
        c.streams.video[0].thread_type = "AUTO"
        decoders[name] = c.decode(video=0)
    sizes = {t.source: t.scaled_size for t in layout.tiles}
    buf = np.zeros((layout.height, layout.width, 3), np.uint8)
    images: dict[str, np.ndarray] = {}
    try:
        for t in range(n):
            for name, dec in decoders.items():
                frame = next(dec, None)
                if frame is not None:
                    images[name] = frame_to_array(frame, size=sizes[name] if scaled else None)
            yield compose(layout, images, out=buf), state[t], state[min(t + 1, n - 1)]
    finally:
        for c in containers.values():
            c.close()


def plain(episodes: list[Path], out: Path, *, scaled: bool) -> int:
    """Decode, tile and encode (LeRobot's codec settings), nothing else."""
    from tacdata.video.encode import VideoEncoder, VideoSettings

    out.mkdir(parents=True, exist_ok=True)
    frames = 0
    for k, ep in enumerate(episodes):
        with VideoEncoder(out / f"ep{k}.mp4", width=640, height=256, fps=30, settings=VideoSettings()) as enc:
            for canvas, _, _ in _canvas_frames(ep, scaled=scaled):
                enc.write(canvas)
                frames += 1
    return frames


def lerobot_record(episodes: list[Path], out: Path, *, streaming: bool, scaled: bool) -> int:
    """LeRobot 0.4.4's own recording path, with or without streaming encoding."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.images.canvas": {
            "dtype": "video",
            "shape": (256, 640, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (8,), "names": None},
        "action": {"dtype": "float32", "shape": (8,), "names": None},
    }
    ds = LeRobotDataset.create(
        "bench/lerobot",
        fps=30,
        features=features,
        root=out,
        video_backend="pyav",
        streaming_encoding=streaming,
    )
    frames = 0
    for ep in episodes:
        task = json.loads((ep / "metadata.json").read_text())["language_instruction"]
        for canvas, state, action in _canvas_frames(ep, scaled=scaled):
            ds.add_frame(
                {
                    "observation.images.canvas": canvas.copy(),
                    "observation.state": state,
                    "action": action,
                    "task": task,
                }
            )
            frames += 1
        ds.save_episode()
    ds.finalize()
    return frames


def tacdata_ingest(
    session: Path, out: Path, workers: int | None, **options: object
) -> tuple[int, list[dict]]:
    from tacdata.ingest import ingest
    from tacdata.schema import default_schema

    result = ingest([session], schema=default_schema(), out=out, workers=workers, **options)
    return result.frames, result.written


def frames_ok(root: Path) -> str:
    """``ok`` when every episode's decoded canvas frames equal its rows, else the findings."""
    from tacdata.dataset import check_dataset

    report = check_dataset(root, load=False)
    bad = [f.to_text() for f in report.errors if f.check in ("videos", "data", "counts")]
    return "ok" if not bad else "; ".join(bad)


def _timed(label: str, fn, *args, **kw) -> tuple[float, object]:
    t0 = time.perf_counter()
    got = fn(*args, **kw)
    dt = time.perf_counter() - t0
    print(f"  {label:28s} {dt:7.1f} s", flush=True)
    return dt, got


def _loop_episode(src: Path, dst: Path, minutes: float) -> int:
    """Build one long episode by looping a short one: videos remuxed (no encode), times shifted."""
    import av
    import polars as pl

    from tacdata.timecols import find_time_column

    dst.mkdir(parents=True)
    shutil.copy(src / "metadata.json", dst / "metadata.json")
    n = pl.read_csv(src / "observation.state.joint_position" / "data.csv").height
    loops = max(1, round(minutes * 60 * 30 / n))
    span_ns = n * 1_000_000_000 // 30
    for folder in sorted(p for p in src.iterdir() if p.is_dir()):
        (dst / folder.name).mkdir()
        for csv in folder.glob("*.csv"):
            df = pl.read_csv(csv)
            col = find_time_column(df.columns)
            scale = {
                "timestamp_ns": 1,
                "timestamp_us": 1e-3,
                "timestamp_ms": 1e-6,
                "timestamp_s": 1e-9,
                "timestamp": 1e-9,
            }[col]
            parts = []
            for k in range(loops):
                part = df.with_columns(pl.col(col) + span_ns * k * scale)
                if "frame_index" in df.columns:
                    part = part.with_columns(pl.col("frame_index") + df.height * k)
                parts.append(part)
            pl.concat(parts).write_csv(dst / folder.name / csv.name)
        video = folder / "video.mp4"
        if video.exists():
            with av.open(str(video)) as inp, av.open(str(dst / folder.name / "video.mp4"), "w") as out:
                vs = inp.streams.video[0]
                os_ = out.add_stream_from_template(template=vs, opaque=True)
                packets = [p for p in inp.demux(vs) if p.size]
                step = packets[1].pts - packets[0].pts
                for k in range(loops):
                    for j, p in enumerate(packets):
                        p.stream = os_
                        p.time_base = vs.time_base  # muxing rescales packets in place
                        p.pts = p.dts = (k * len(packets) + j) * step
                        p.duration = step
                        out.mux(p)
    return n * loops


def _memory_child(src: Path, out: Path) -> None:
    from tacdata.ingest import ingest
    from tacdata.schema import default_schema

    t0 = time.perf_counter()
    result = ingest([src], schema=default_schema(), out=out, workers=1)
    hwm = next(
        line for line in Path("/proc/self/status").read_text().splitlines() if line.startswith("VmHWM")
    )
    print(
        json.dumps(
            {"frames": result.frames, "seconds": time.perf_counter() - t0, "hwm_kib": int(hwm.split()[1])}
        )
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, default=None, help="work folder to keep (default: temporary)")
    parser.add_argument("--size", default="480x640", help="camera and tactile size HxW")
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the memory-test episode")
    parser.add_argument("--quick", action="store_true", help="skip the copy-mode and memory measurements")
    parser.add_argument("--memory-only", action="store_true", help="only the long-episode memory measurement")
    parser.add_argument("--memory-child", nargs=2, type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.memory_child:
        _memory_child(*args.memory_child)
        return 0
    h, w = (int(v) for v in args.size.split("x"))
    work = args.keep or Path(tempfile.mkdtemp(prefix="tacdata-bench-ingest-"))
    session = work / "raw"
    _record(session, (h, w))
    episodes = sorted(session.glob("*/*/episode_*"))
    runs = work / "runs"
    shutil.rmtree(runs, ignore_errors=True)
    runs.mkdir(parents=True)
    if not args.memory_only:
        _timing(session, episodes, runs, quick=args.quick)
    if not args.quick:
        _memory(work, episodes, runs, args.minutes)
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def _timing(session: Path, episodes: list[Path], runs: Path, *, quick: bool) -> None:
    cores = os.cpu_count() or 1
    importlib.import_module("lerobot.datasets.lerobot_dataset")  # every run starts with it imported

    print(f"timing on {cores} cores ({len(episodes)} episodes):", flush=True)
    t: dict[str, float] = {}
    n: dict[str, int] = {}
    for scaled, tag in ((False, "opencv"), (True, "scaled")):
        t[f"plain-{tag}"], n[f"plain-{tag}"] = _timed(
            f"plain loop, {tag} tiling", plain, episodes, runs / f"plain-{tag}", scaled=scaled
        )
    t["tacdata1"], (n["tacdata1"], _) = _timed(
        "tacdata ingest, 1 worker", tacdata_ingest, session, runs / "tacdata1", 1
    )
    t["tacdata"], _ = _timed(
        f"tacdata ingest, {cores} workers", tacdata_ingest, session, runs / "tacdata", None
    )
    for scaled, tag in ((False, "opencv"), (True, "scaled")):
        for streaming, kind in ((True, "lerobot-stream"), (False, "lerobot")):
            label = f"{kind}, {tag} tiling"
            key = f"{kind}-{tag}"
            t[key], n[key] = _timed(
                label, lerobot_record, episodes, runs / key, streaming=streaming, scaled=scaled
            )
    best = min(t["tacdata1"], t["tacdata"])
    print("frames kept (decoded == rows):")
    for name in ("tacdata1", "tacdata", *(k for k in t if k.startswith("lerobot"))):
        print(f"  {name:28s} {frames_ok(runs / name)}")
    print("frames: " + ", ".join(f"{k} {v}" for k, v in n.items()))
    print("ratios (best tacdata run); LeRobot fed the canvases of the plain loop with the same tiling:")
    for tag, what in (
        ("opencv", "OpenCV resize, as a script tiles"),
        ("scaled", "scaled in FFmpeg, as tacdata tiles"),
    ):
        print(f"  tiling: {what}")
        print(f"    lerobot default / tacdata    {t[f'lerobot-{tag}'] / best:5.2f}x  (target >= 3)")
        print(f"    lerobot streaming / tacdata  {t[f'lerobot-stream-{tag}'] / best:5.2f}x  (target >= 1.1)")
        print(f"    tacdata / plain loop         {best / t[f'plain-{tag}']:5.2f}x  (target <= 1.2)")
        print(
            f"    lerobot default / plain      {t[f'lerobot-{tag}'] / t[f'plain-{tag}']:5.2f}x,  "
            f"lerobot streaming / plain {t[f'lerobot-stream-{tag}'] / t[f'plain-{tag}']:5.2f}x"
        )
    if quick:
        return
    print("tactile view features, copy vs encode (x265 GOP 120 re-encode):", flush=True)
    from tacdata.ingest import TactileMode
    from tacdata.video.encode import VideoSettings

    tac = VideoSettings(codec="libx265", gop=120, crf=28)
    for mode in (TactileMode.COPY, TactileMode.ENCODE):
        _, (_, written) = _timed(
            f"view features, tactile {mode.value}",
            tacdata_ingest,
            session,
            runs / f"views-{mode.value}",
            1,
            view_features=True,
            tactile_mode=mode,
            tactile_video=tac,
        )
        enc = sum(
            v for e in written for k, v in e.timings.items() if k.startswith("encode") and "tactile" in k
        )
        rmx = sum(v for e in written for k, v in e.timings.items() if k.startswith("remux"))
        print(f"    tactile encode {enc:6.2f} s, remux {rmx:5.2f} s")


def _memory(work: Path, episodes: list[Path], runs: Path, minutes: float) -> None:
    print(f"peak memory, one {minutes:g}-minute episode (fresh process, workers 1):", flush=True)
    long_src = work / "long" / "episode_long"
    if not long_src.exists():
        frames = _loop_episode(episodes[0], long_src, minutes)
        print(f"  built {frames} frames by looping episode 0", flush=True)
    out = runs / "long"
    got = subprocess.run(
        [sys.executable, __file__, "--memory-child", str(long_src), str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    stats = json.loads(got.stdout.strip().splitlines()[-1])
    print(
        f"  {stats['frames']} frames in {stats['seconds']:.1f} s, "
        f"peak RSS {stats['hwm_kib'] / 1024:.0f} MiB (target < 2048)"
    )
    print(f"  frames kept: {frames_ok(out)}")


if __name__ == "__main__":
    sys.exit(main())
