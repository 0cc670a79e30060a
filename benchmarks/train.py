"""Training-sample throughput: plain LeRobotDataset vs Stage1Dataset vs Stage2Dataset.

All three read the same 256x640 AV1 canvas dataset (LeRobot's default codec, GOP 2) made by
``tacdata ingest`` from three synthetic 480x640 episodes, through a ``DataLoader`` with
``num_workers`` 0 and 2 in the same run, drawing the same shuffled sample indices. The plain
dataset gets the Stage-1 ``delta_timestamps`` (13 canvas frames at stride 4, 48 actions).
Targets: Stage 1 >= 1.5x plain at each one's best worker count; Stage 2 <= 30% slower
than Stage 1.

    .venv/bin/python benchmarks/train.py [--dataset DIR] [--keep DIR] [--samples N]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def make_dataset(work: Path) -> Path:
    """Record 3 synthetic 480x640 plug episodes and ingest them with the default options."""
    from tacdata.ingest import ingest
    from tacdata.schema import default_schema
    from tacdata.synth import SynthConfig, record_session

    raw, out = work / "raw", work / "dataset"
    if (out / "meta" / "info.json").is_file():
        return out
    t0 = time.perf_counter()
    record_session(raw, SynthConfig(tasks=("plug",), episodes=3, seed=0), workers=2)
    ingest([raw], schema=default_schema(), out=out, workers=2)
    print(f"dataset: {out} ({time.perf_counter() - t0:.0f} s to record and ingest)", flush=True)
    return out


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children (DataLoader workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def throughput(dataset: Any, order: list[int], workers: int, collate: Callable | None) -> tuple[float, float]:
    """Samples/s through a DataLoader (batch 4) and CPU ms per sample (workers included).

    Wall time excludes the first batch (worker start-up); CPU time covers the whole run.
    """
    from torch.utils.data import DataLoader, Subset

    loader = DataLoader(
        Subset(dataset, order), batch_size=4, num_workers=workers, collate_fn=collate, shuffle=False
    )
    cpu0 = _cpu_s()
    it = iter(loader)
    next(it)
    t0 = time.perf_counter()
    n = sum(len(batch["index"]) for batch in it)
    wall = time.perf_counter() - t0
    del it  # workers exit and are reaped, so their CPU time is counted
    return n / wall, 1000 * (_cpu_s() - cpu0) / len(order)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, help="use this tacdata dataset instead of making one")
    parser.add_argument("--keep", type=Path, help="make (or reuse) the dataset in this folder")
    parser.add_argument("--samples", type=int, default=164, help="samples per measurement (default 164)")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds, best kept (default 2)")
    args = parser.parse_args()

    import numpy as np

    from tacdata.train import Stage1Dataset, Stage2Dataset, collate

    with tempfile.TemporaryDirectory(prefix="tacdata-bench-train-") as tmp:
        root = args.dataset or make_dataset(args.keep or Path(tmp))
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        stage1 = Stage1Dataset(root, progress=False)
        stage2 = Stage2Dataset(root, index=stage1.index, stats=stage1.stats, tactile_source="canvas")
        fps = stage1.index.fps
        canvas = stage1.index.canvas_key
        plain = LeRobotDataset(
            "bench/plain",
            root=root,
            video_backend="pyav",
            delta_timestamps={
                canvas: [4 * i / fps for i in range(13)],
                "action": [k / fps for k in range(48)],
            },
        )
        order = np.random.default_rng(0).permutation(len(stage1))[: args.samples].tolist()
        rows: dict[str, dict[int, float]] = {}
        cpu: dict[str, dict[int, float]] = {}
        for rnd in range(args.rounds):  # interleaved rounds, best kept: robust to load spikes
            for workers in (0, 2):
                for name, ds, fn in (
                    ("plain LeRobotDataset", plain, None),
                    ("Stage1Dataset", stage1, collate),
                    ("Stage2Dataset", stage2, collate),
                ):
                    rate, ms = throughput(ds, order, workers, fn)
                    rows.setdefault(name, {})
                    cpu.setdefault(name, {})
                    rows[name][workers] = max(rows[name].get(workers, 0.0), rate)
                    cpu[name][workers] = min(cpu[name].get(workers, 1e9), ms)
                    print(
                        f"round {rnd} {name:22s} workers={workers}: {rate:6.1f} samples/s, "
                        f"{ms:6.1f} CPU ms/sample",
                        flush=True,
                    )
        print()
        print("best of rounds: samples/s (CPU ms per sample)")
        for name, r in rows.items():
            cells = [f"workers={w}: {v:6.1f}/s ({cpu[name][w]:5.1f} ms)" for w, v in r.items()]
            print(f"{name:22s} " + "  ".join(cells))
        best = {name: max(r.values()) for name, r in rows.items()}
        s1 = best["Stage1Dataset"] / best["plain LeRobotDataset"]
        slow = 1 - best["Stage2Dataset"] / best["Stage1Dataset"]
        per_frame = sum(a.nbytes for a in (stage1.index.state, stage1.index.action, stage1.index.timestamp))
        print(f"episodes {len(stage1.index.episodes)}, frames {len(stage1)}, samples per run {len(order)}")
        print(f"Stage 1 / plain (best worker counts): {s1:.2f}x (target >= 1.5x)")
        print(f"Stage 2 vs Stage 1: {100 * slow:.0f}% slower (target <= 30%)")
        cpu1, cpu2, cpu0 = (
            min(cpu[n].values()) for n in ("Stage1Dataset", "Stage2Dataset", "plain LeRobotDataset")
        )
        print(f"CPU per sample: plain / Stage 1 {cpu0 / cpu1:.2f}x, Stage 2 / Stage 1 {cpu2 / cpu1:.2f}x")
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"index memory: {per_frame / len(stage1):.0f} bytes per frame; no video held between samples")
        print(f"peak RSS of this process: {rss:.0f} MiB")
        ok = s1 >= 1.5 and slow <= 0.30
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
