"""Ray executor benchmark: ingest and phases of 20 small episodes, local pool vs Ray, same run.

Records (once) a 20-episode synthetic session at the test sizes, starts a local Ray cluster
with as many CPUs as the local pool has workers (loopback only), warms its workers with one
trivial task each, then times, interleaved per repeat:

1. ``ingest`` with the local process pool (``workers=N``) and through ``RayExecutor``;
2. ``run_phases`` with ``workers=N`` and through ``RayExecutor`` (no figures).

Prints seconds and the overhead ratio Ray / local (target < 1.25 for ingest on 2 cores),
plus the cluster start-up time, which a long run pays once.
Usage: ``.venv/bin/python benchmarks/ray.py [--episodes 20] [--workers 2] [--repeat 1] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

# this file is called ray.py: keep its folder off the path so `import ray` finds Ray
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from tacdata.executor.ray_cluster import LOCAL_CLUSTER_ENV  # noqa: E402

os.environ.update(LOCAL_CLUSTER_ENV)  # before ray is imported
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def record(root: Path, episodes: int) -> Path:
    """Record (once) the benchmark session: small cameras, every task preset in turn."""
    from tacdata.synth import PRESETS, SynthConfig, record_session

    out = root / f"raw_{episodes}"
    if not out.exists():
        tasks = tuple(PRESETS)
        per_task = max(1, episodes // len(tasks))
        config = SynthConfig(
            tasks=tasks, episodes=per_task, seed=11, rgb_size=(96, 128), tactile_size=(120, 160)
        )
        record_session(out, config, workers=2)
    return out


def _noop(x: int) -> int:
    return x


def time_ingest(
    raw: Path, out: Path, workers: int, executor: object | None
) -> tuple[float, int, list[float]]:
    """Seconds, frames, and per-episode seconds the driver spent appending (executor runs only).

    Through an executor, ingest hears a ``frames`` event when a staged episode reaches the
    driver and an ``episode`` event once the writer appended it: the gap is the serial part.
    """
    from tacdata.ingest import EpisodeStatus, ProgressEvent, ProgressKind, ingest
    from tacdata.schema import default_schema

    appending: list[float] = []
    arrived = [0.0]

    def on_progress(e: ProgressEvent) -> None:
        if e.kind is ProgressKind.FRAMES:
            arrived[0] = time.perf_counter()
        elif e.kind is ProgressKind.EPISODE and e.status is EpisodeStatus.DONE and arrived[0]:
            appending.append(time.perf_counter() - arrived[0])
            arrived[0] = 0.0

    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    result = ingest(
        [raw], schema=default_schema(), out=out, workers=workers, executor=executor, progress=on_progress
    )
    return time.perf_counter() - started, result.frames, appending


def time_phases(raw: Path, out: Path, workers: int, executor: object | None) -> float:
    """Seconds of a fresh ``run_phases`` over ``raw`` (no figures)."""
    from tacdata.phases import run_phases

    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    run_phases([raw], out, figures=False, workers=workers, executor=executor)
    return time.perf_counter() - started


def main() -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--keep", type=Path, default=None, help="reuse/keep the session in DIR")
    args = parser.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="tacdata-bench-ray-"))
    root.mkdir(parents=True, exist_ok=True)
    raw = record(root, args.episodes)
    n = len(list(raw.glob("*/*/episode_*")))

    from tacdata.executor import RayExecutor

    started = time.perf_counter()
    ray_exec = RayExecutor(num_cpus=args.workers)
    list(ray_exec.map(_noop, list(range(args.workers))))
    startup = time.perf_counter() - started
    import ray

    nodes = sorted({n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]})
    rows: dict[str, list[float]] = {
        "ingest local": [],
        "ingest ray": [],
        "phases local": [],
        "phases ray": [],
    }
    frames = 0
    appends: list[list[float]] = []
    try:
        for _ in range(args.repeat):
            t, frames, _ = time_ingest(raw, root / "ds_local", args.workers, None)
            rows["ingest local"].append(t)
            t, _, append = time_ingest(raw, root / "ds_ray", args.workers, ray_exec)
            rows["ingest ray"].append(t)
            appends.append(append)
            rows["phases local"].append(time_phases(raw, root / "q2_local", args.workers, None))
            rows["phases ray"].append(time_phases(raw, root / "q2_ray", args.workers, ray_exec))
    finally:
        ray_exec.close()
    best = {k: min(v) for k, v in rows.items()}
    print(f"{n} episodes, {frames} frames, {args.workers} workers / Ray CPUs, best of {args.repeat}")
    print(f"Ray local cluster start-up (once per run): {startup:.1f} s, node addresses {nodes}")
    print("| stage | local | Ray | Ray / local (target < 1.25) |")
    print("|---|---|---|---|")
    for stage in ("ingest", "phases"):
        a, b = best[f"{stage} local"], best[f"{stage} ray"]
        print(f"| {stage} | {a:.1f} s | {b:.1f} s | **{b / a:.2f}** |")
    per_ep = min(appends, key=sum)
    a = sum(per_ep) / len(per_ep)
    s_ep = best["ingest local"] * args.workers / n
    print(
        f"driver append (serial): {a * 1000:.0f} ms/episode (first {per_ep[0] * 1000:.0f}, "
        f"last {per_ep[-1] * 1000:.0f}); staging: ~{s_ep:.1f} core-s/episode; "
        f"ingest speed-up saturates near {s_ep / a:.0f} cores in all"
    )
    if args.keep is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
