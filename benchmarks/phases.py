"""``tacdata phases`` benchmark: the whole Q2 analysis against plain PyAV decoding.

Records a synthetic session (plug episodes, tactile sensors at 480x640 like the real rig; the
RGB cameras are small because phases never reads them), then, in the same run:

1. the baseline: decode every tactile stream of the session to rgb24 with PyAV in one
   process (PyAV's default decoder settings, as plain code would);
2. ``run_phases`` with ``workers=1`` and ``workers=2`` (every output, figures included, and
   again without figures);
3. peak memory (``ru_maxrss`` of a fresh process) of ``analyse_episode`` on one episode and on
   the same episode made four times longer (its tactile packets and gripper rows repeated,
   remuxed without re-encoding), to show memory does not grow with episode length.

4. ``--lag 1,5`` (both lags from one decode) and ``tacdata audit`` (``run_audit``) against
   the single-lag analysis, all with ``workers=1`` and no figures.

Prints the ratios (targets: analysis / decode <= 1.3, workers 1 / workers 2 >= 1.7, memory
4x / 1x ~ 1, lags 1,5 / lag 1 <= 1.2, audit / phases <= 1.1). ``--parts audit`` runs only the
decode baseline and part 4. It also times the same decode on one thread, as the workers decode, in this
process and split over two warm processes: their ratio is about the most two workers can gain
on the machine at that moment (on a shared, loaded machine it is well below 2). Sixteen
episodes by default: with eight, the pool's fixed start-up (about half a second of imports)
weighs on the ratio.
Usage: ``.venv/bin/python benchmarks/phases.py [--episodes 16] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TACTILE = ("left_wrist_left_tactile", "left_wrist_right_tactile")
JOINTS = "observation.state.joint_position"


def record(root: Path, episodes: int, size: tuple[int, int]) -> Path:
    """Record (once) the benchmark session."""
    from tacdata.synth import SynthConfig, record_session

    out = root / f"raw_{episodes}x{size[0]}x{size[1]}"
    if not out.exists():
        config = SynthConfig(
            tasks=("plug",),
            episodes=episodes,
            seed=5,
            rgb_size=(96, 128),
            tactile_size=size,
            second_third_view=False,
        )
        record_session(out, config, workers=2)
    return out


def tactile_videos(root: Path) -> list[Path]:
    """Every tactile video of the session."""
    return sorted(p for name in TACTILE for p in root.rglob(f"observation.image.{name}/video.mp4"))


def decode_baseline(videos: list[Path], *, one_thread: bool = False) -> tuple[float, int]:
    """Plain PyAV: decode each stream to rgb24, nothing else (seconds, frames).

    PyAV's default decoder threads, or ``one_thread`` as each ``run_phases`` worker decodes.
    """
    import av

    start = time.perf_counter()
    frames = 0
    for path in videos:
        with av.open(str(path)) as container:
            if one_thread:
                container.streams.video[0].codec_context.thread_count = 1
            for frame in container.decode(video=0):
                frame.to_ndarray(format="rgb24")
                frames += 1
    return time.perf_counter() - start, frames


def _decode_one(path: Path) -> int:
    return decode_baseline([path], one_thread=True)[1]


def decode_parallel(videos: list[Path], pool: object) -> float:
    """The machine's ceiling for 2 workers: the same decode (one thread per process) split over a
    warm 2-process pool, against the PyAV-defaults baseline."""
    start = time.perf_counter()
    list(pool.map(_decode_one, videos))  # type: ignore[attr-defined]
    return time.perf_counter() - start


def analysis(root: Path, out: Path, workers: int, figures: bool, lags: tuple[int, ...] = (1,)) -> float:
    """Wall time of ``run_phases`` over the session (every lag of ``lags`` from one decode)."""
    from tacdata.phases import PhaseOptions, run_phases

    shutil.rmtree(out, ignore_errors=True)
    options = PhaseOptions(lag=lags[0], extra_lags=lags[1:])
    start = time.perf_counter()
    run_phases([root], out, workers=workers, figures=figures, options=options)
    return time.perf_counter() - start


def audit(root: Path, out: Path, workers: int) -> float:
    """Wall time of ``run_audit`` (the analysis and the audit from one decode), no figures."""
    from tacdata.audit import run_audit

    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    run_audit([root], out, workers=workers, figures=False)
    return time.perf_counter() - start


def repeat_episode(src: Path, dst: Path, times: int) -> Path:
    """A ``times`` longer copy of an episode: tactile packets remuxed ``times`` over, rows repeated."""
    import av

    dst.mkdir(parents=True)
    shutil.copy(src / "metadata.json", dst / "metadata.json")
    (dst / JOINTS).mkdir()
    with (src / JOINTS / "data.csv").open() as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    with (dst / JOINTS / "data.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        period = float(body[1][0]) - float(body[0][0])
        span = float(body[-1][0]) - float(body[0][0]) + period
        for k in range(times):
            for row in body:
                w.writerow([f"{float(row[0]) + k * span:.3f}", *row[1:]])
    for name in TACTILE:
        folder = dst / f"observation.image.{name}"
        folder.mkdir()
        with av.open(str(src / f"observation.image.{name}" / "video.mp4")) as inp:
            packets = [p for p in inp.demux(video=0) if p.size > 0]
            vin = inp.streams.video[0]
            with av.open(str(folder / "video.mp4"), "w") as out:
                vout = out.add_stream_from_template(vin)
                step = max(p.pts for p in packets) + (packets[1].pts - packets[0].pts)
                for k in range(times):
                    for p in packets:
                        p.pts += step if k else 0
                        p.dts += step if k else 0
                        p.stream = vout
                        out.mux(p)
    return dst


_MEMORY_SCRIPT = """
import sys
from pathlib import Path
from tacdata.phases import PhaseOptions, analyse_episode
from tacdata.schema import default_schema
from tacdata.sources.folder.reader import FolderEpisode

def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])

schema = default_schema()
reader = FolderEpisode(Path(sys.argv[1]))
reader.read_table(schema.gripper.key)  # warm the CSV reader's one-off allocations
before = hwm()
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # reset the high-water mark to the current RSS
a = analyse_episode(reader, options=PhaseOptions(), gripper=schema.gripper,
                    tactile_streams=[v.key for v in schema.tactile_views], fps=30.0)
print(a.frames, before, hwm())
"""


def peak_memory(episode: Path) -> tuple[int, float, float]:
    """(frames, peak MiB before the analysis, peak MiB during it) of a fresh process."""
    out = subprocess.run(
        [sys.executable, "-c", _MEMORY_SCRIPT, str(episode)], capture_output=True, text=True, check=True
    )
    frames, before, after = out.stdout.split()
    return int(frames), int(before) / 1024, int(after) / 1024


def episode_costs(root: Path, repeats: int) -> dict[str, float]:
    """In this process, on the first episode (best of ``repeats``; steadier than whole runs on a
    shared machine): the analysis at lag 1, at lags 1 and 5, with the audit's thumbnails, and
    ``audit_episode`` on its result."""
    from tacdata.audit import AuditOptions, audit_episode
    from tacdata.phases import PhaseOptions, analyse_episode
    from tacdata.schema import default_schema
    from tacdata.sources.folder.reader import FolderEpisode

    schema = default_schema()
    reader = FolderEpisode(sorted(p.parent for p in root.rglob("metadata.json"))[0])
    kw = {"gripper": schema.gripper, "tactile_streams": [v.key for v in schema.tactile_views], "fps": 30.0}
    best: dict[str, float] = {}
    for _ in range(repeats):
        for key, options, thumbs in (
            ("episode_lag1", PhaseOptions(), False),
            ("episode_lag15", PhaseOptions(extra_lags=(5,)), False),
            ("episode_audit_decode", PhaseOptions(), True),
        ):
            start = time.perf_counter()
            analysis = analyse_episode(reader, options=options, thumbnails=thumbs, **kw)  # type: ignore[arg-type]
            best[key] = min(best.get(key, float("inf")), time.perf_counter() - start)
        start = time.perf_counter()
        audit_episode(analysis, reader, AuditOptions())
        best["episode_audit_episode"] = min(
            best.get("episode_audit_episode", float("inf")), time.perf_counter() - start
        )
    return best


def audit_part(root: Path, work: Path, videos: list[Path], args: argparse.Namespace) -> int:
    """Part 4 alone: one lag, two lags from one decode, and the audit (best of ``repeats``)."""
    best: dict[str, float] = {}
    runs = [
        ("decode", lambda: decode_baseline(videos, one_thread=True)[0]),
        ("lag1", lambda: analysis(root, work / "o1", 1, False)),
        ("lag15", lambda: analysis(root, work / "o15", 1, False, (1, 5))),
        ("audit", lambda: audit(root, work / "oa", 1)),
    ]
    for r in range(args.repeats):
        # every other round in reverse: the shared machine's speed drifts within a run, and a
        # fixed order would charge the drift to whichever measurement comes last
        for key, fn in runs if r % 2 == 0 else runs[::-1]:
            best[key] = min(best.get(key, float("inf")), fn())
    best.update(episode_costs(root, args.repeats))
    results = {
        "episodes": args.episodes,
        "tactile_size": args.size,
        **{f"{k}_s": round(v, 3) for k, v in best.items()},
        "lags_1_5_over_lag_1": round(best["lag15"] / best["lag1"], 3),
        "audit_over_phases": round(best["audit"] / best["lag1"], 3),
        "episode_lags_1_5_over_lag_1": round(best["episode_lag15"] / best["episode_lag1"], 3),
        "episode_audit_over_phases": round(
            (best["episode_audit_decode"] + best["episode_audit_episode"]) / best["episode_lag1"], 3
        ),
    }
    print(json.dumps(results, indent=2))
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if results["lags_1_5_over_lag_1"] <= 1.2 and results["audit_over_phases"] <= 1.1 else 1


def main() -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--size", default="480x640", help="tactile sensor size HxW")
    parser.add_argument("--keep", type=Path, default=None, help="reuse/keep the recorded session here")
    parser.add_argument("--repeats", type=int, default=2, help="runs per measurement (best is kept)")
    parser.add_argument("--parts", choices=("all", "audit"), default="all", help="audit: only part 4")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    work = args.keep or Path(tempfile.mkdtemp(prefix="tacdata-bench-phases-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    root = record(work, args.episodes, size)  # type: ignore[arg-type]
    print(f"session: {root} ({time.perf_counter() - t0:.0f} s to record)", flush=True)
    videos = tactile_videos(root)
    analysis(root, work / "warmup", 1, True)  # imports, page cache
    if args.parts == "audit":
        return audit_part(root, work, videos, args)
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn, not forkserver: a process has one forkserver, and starting it here (without
    # tacdata's preload) would make every later pool of run_phases import the analysis again
    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
    list(pool.map(_decode_one, videos[:2]))  # warm
    best = {}
    for _ in range(args.repeats):
        for key, fn in (
            ("decode", lambda: decode_baseline(videos)[0]),
            ("decode1t", lambda: decode_baseline(videos, one_thread=True)[0]),
            ("decode2", lambda: decode_parallel(videos, pool)),
            ("w1", lambda: analysis(root, work / "out1", 1, True)),
            ("w2", lambda: analysis(root, work / "out2", 2, True)),
            ("w1_nofig", lambda: analysis(root, work / "out1", 1, False)),
            ("w2_nofig", lambda: analysis(root, work / "out2", 2, False)),
            ("lag15", lambda: analysis(root, work / "out1", 1, False, (1, 5))),
            ("audit", lambda: audit(root, work / "outa", 1)),
        ):
            best[key] = min(best.get(key, float("inf")), fn())
    pool.shutdown()
    _, frames = decode_baseline(videos)
    episode = sorted(p.parent for p in root.rglob("metadata.json"))[0]
    long = work / "long" / "episode_x4"
    if not long.exists():
        repeat_episode(episode, long, 4)
    short_mem = peak_memory(episode)
    long_mem = peak_memory(long)
    results = {
        "episodes": args.episodes,
        "tactile_size": args.size,
        "tactile_frames_decoded": frames,
        "decode_s": round(best["decode"], 3),
        "decode_1_thread_s": round(best["decode1t"], 3),
        "decode_2_processes_s": round(best["decode2"], 3),
        "decode_speedup_2_processes": round(best["decode1t"] / best["decode2"], 3),
        "workers1_s": round(best["w1"], 3),
        "workers2_s": round(best["w2"], 3),
        "workers1_nofig_s": round(best["w1_nofig"], 3),
        "workers2_nofig_s": round(best["w2_nofig"], 3),
        "analysis_over_decode_workers1": round(best["w1"] / best["decode"], 3),
        "analysis_over_decode_workers1_nofig": round(best["w1_nofig"] / best["decode"], 3),
        "analysis_over_decode_workers2": round(best["w2"] / best["decode"], 3),
        "speedup_workers2": round(best["w1"] / best["w2"], 3),
        "speedup_workers2_nofig": round(best["w1_nofig"] / best["w2_nofig"], 3),
        "memory_1x": {
            "frames": short_mem[0],
            "before_mib": round(short_mem[1]),
            "peak_mib": round(short_mem[2], 1),
        },
        "memory_4x": {
            "frames": long_mem[0],
            "before_mib": round(long_mem[1]),
            "peak_mib": round(long_mem[2], 1),
        },
        "memory_ratio_4x_over_1x": round(long_mem[2] / short_mem[2], 3),
        "lags_1_5_over_lag_1": round(best["lag15"] / best["w1_nofig"], 3),
        "audit_over_phases": round(best["audit"] / best["w1_nofig"], 3),
    }
    print(json.dumps(results, indent=2))
    ok = (
        results["analysis_over_decode_workers1_nofig"] <= 1.3
        and results["speedup_workers2_nofig"] >= 1.7
        and results["memory_ratio_4x_over_1x"] <= 1.1
        and results["lags_1_5_over_lag_1"] <= 1.2
        and results["audit_over_phases"] <= 1.1
    )
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
