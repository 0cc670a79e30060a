"""Training-sample throughput: plain LeRobotDataset vs Stage1Dataset vs Stage2Dataset, raw and stress.

All read the same 256x640 AV1 canvas dataset (LeRobot's default codec, GOP 2) made by ``tacdata
ingest --view-features`` from three synthetic 480x640 episodes, through a ``DataLoader`` with
``num_workers`` 0 and 2 in the same run, drawing the same shuffled sample indices. The plain
dataset gets the Stage-1 ``delta_timestamps`` (13 canvas frames at stride 4, 48 actions).
Targets: with ``tactile="stress"`` at most 1.25x the time per sample of ``tactile="raw"``
(Stage 1 and Stage 2; the median over rounds of each round's ratio, raw and stress measured
back to back, stress first in every other round); both at least 1.5x the
fastest plain path: LeRobot's pyav backend and its default, torchcodec. torchcodec needs
FFmpeg's libraries on the library path when its process starts
(``tacdata.video.torchcodec_libs``), so when it does not load in this process each of its
measurements runs in a fresh Python started with PyAV's bundled libraries linked and on
``LD_LIBRARY_PATH`` (same dataset, same sample order, same rounds). Also shown: the tactile
references cached per worker weigh the same for every episode whatever its length, and the
stress maps computed on the stored 480x640 tactile views (``tactile_source="features"``)
against the 128x128 canvas tiles (the default): time per sample and how much the maps differ.

    .venv/bin/python benchmarks/train.py [--dataset DIR] [--keep DIR] [--samples N] [--rounds N]
        [--plain-rounds N]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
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
    ingest([raw], schema=default_schema(), out=out, workers=2, view_features=True)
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


def _plain(root: Path, canvas: str, fps: float, backend: str) -> Any:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(
        f"bench/plain-{backend}",
        root=root,
        video_backend=backend,
        delta_timestamps={canvas: [4 * i / fps for i in range(13)], "action": [k / fps for k in range(48)]},
    )


def _torchcodec_loads() -> bool:
    try:
        from torchcodec.decoders import VideoDecoder  # noqa: F401
    except Exception:  # missing FFmpeg libraries raise RuntimeError/OSError
        return False
    return True


def torchcodec_env(work: Path) -> dict[str, str] | None:
    """The environment a fresh process needs for torchcodec to load, or ``None`` when it cannot."""
    from tacdata.video.torchcodec_libs import link_libs, torchcodec_loads

    folder = link_libs(work / "ffmpeg")
    loads, why = torchcodec_loads(folder)
    if not loads:
        print(f"torchcodec does not load even with PyAV's FFmpeg linked ({why}): plain path with pyav only")
        return None
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(folder), env.get("LD_LIBRARY_PATH")) if p)
    return env


class PlainInSubprocess:
    """The plain path of one backend measured by a fresh ``python benchmarks/train.py --plain``."""

    def __init__(self, root: Path, backend: str, env: dict[str, str]) -> None:
        self.root, self.backend, self.env = root, backend, env

    def throughput(self, order: list[int], workers: int) -> tuple[float, float]:
        args = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--dataset",
            str(self.root),
            "--plain",
            self.backend,
        ]
        args += ["--workers", str(workers), "--order", ",".join(map(str, order))]
        run = subprocess.run(args, env=self.env, capture_output=True, text=True, timeout=1800, check=False)
        if run.returncode != 0:
            raise RuntimeError(f"plain {self.backend} measurement failed: {run.stderr[-2000:]}")
        result = json.loads(run.stdout.strip().splitlines()[-1])
        return float(result["rate"]), float(result["cpu_ms"])


def plain_only(root: Path, backend: str, workers: int, order: list[int]) -> int:
    """``--plain``: one plain-path measurement, printed as JSON (run by :class:`PlainInSubprocess`)."""
    from tacdata.train import DatasetIndex

    ix = DatasetIndex.open(root)
    plain = _plain(root, ix.canvas_key, ix.fps, backend)
    if plain.video_backend != backend:
        raise RuntimeError(f"LeRobotDataset picked {plain.video_backend!r}, not {backend!r}")
    rate, ms = throughput(plain, order, workers, None)
    print(json.dumps({"rate": rate, "cpu_ms": ms}))
    return 0


def reference_figure(stage1: Any) -> None:
    """Bytes of the cached tactile references of each episode next to its length, and the bound."""
    sizes = []
    for ep in sorted(stage1.index.episodes.values(), key=lambda e: e.length):
        refs = stage1._episode_references(ep)
        sizes.append((ep.length, sum(a.nbytes for ref in refs for a in ref)))
    cells = ", ".join(f"{n} frames: {b / 1024:.0f} KiB" for n, b in sizes)
    same = len({b for _, b in sizes}) == 1
    budget = stage1._references.max_bytes
    print(
        f"tactile references per episode (stress, canvas tiles): {cells} "
        f"({'the same for every length' if same else 'NOT the same for every length'}); "
        f"per worker at most {budget / 2**20:.0f} MiB = {budget // max(b for _, b in sizes)} episodes"
    )


def bytes_figure(datasets: dict[str, Any], i: int) -> None:
    """Bytes of one sample's tensors per configuration: what a worker writes to shared memory.

    In a ``DataLoader`` worker each batch is new shared memory, whose pages cost more to fault
    in than the copy itself (about 2 ms per MB on the 2-core benchmark VM), so the extra bytes
    of the maps weigh beside the transform.
    """
    import torch

    cells = []
    for name, ds in datasets.items():
        sample = ds[i]
        mib = sum(v.numel() * v.element_size() for v in sample.values() if isinstance(v, torch.Tensor))
        cells.append(f"{name} {mib / 2**20:.2f} MiB")
    print("tensor bytes per sample: " + ", ".join(cells))


def source_figure(stage1: Any, n: int = 12) -> None:
    """Stress on the stored per-view tactile videos vs on the canvas tiles: cost and difference."""
    import numpy as np

    from tacdata.canvas import Fit
    from tacdata.train import Stage1Dataset
    from tacdata.train.views import fit_view

    if not stage1.index.tactile_features():
        print("no stored tactile features: source comparison skipped")
        return
    feats = Stage1Dataset(
        stage1.index.root, index=stage1.index, stats=stage1.stats, tactile_source="features"
    )
    picks = np.linspace(0, len(stage1) - 1, n).astype(int).tolist()
    times, diffs = {}, []
    for name, ds in (("canvas tiles", stage1), ("stored views", feats)):
        ds[picks[0]]
        t0 = time.perf_counter()
        for i in picks:
            ds[i]
        times[name] = 1000 * (time.perf_counter() - t0) / n
    for i in picks:
        a, b = stage1[i]["tactile"], feats[i]["tactile"]
        b = fit_view(b, tuple(a.shape[-2:]), Fit.STRETCH)
        diffs.append(float((a - b).abs().mean()))
    print(
        f"stress source: canvas tiles {times['canvas tiles']:.0f} ms/sample, stored views "
        f"{times['stored views']:.0f} ms/sample (num_workers=0); mean |map difference| at 128x128 "
        f"{np.mean(diffs):.4f} (maps span [-1, 1])"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, help="use this tacdata dataset instead of making one")
    parser.add_argument("--keep", type=Path, help="make (or reuse) the dataset in this folder")
    parser.add_argument("--samples", type=int, default=164, help="samples per measurement (default 164)")
    parser.add_argument(
        "--rounds", type=int, default=7, help="interleaved rounds of the tacdata paths (default 7)"
    )
    parser.add_argument(
        "--plain-rounds", type=int, default=2, help="of which the plain paths run in the first N (default 2)"
    )
    parser.add_argument("--plain", help=argparse.SUPPRESS)  # internal: one plain measurement
    parser.add_argument("--workers", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--order", help=argparse.SUPPRESS)
    args = parser.parse_args()
    args.plain_rounds = max(1, min(args.plain_rounds, args.rounds))  # the 1.5x target needs one
    if args.plain:
        return plain_only(args.dataset, args.plain, args.workers, [int(i) for i in args.order.split(",")])

    import numpy as np

    from tacdata.train import Stage1Dataset, Stage2Dataset, collate

    with tempfile.TemporaryDirectory(prefix="tacdata-bench-train-") as tmp:
        root = args.dataset or make_dataset(args.keep or Path(tmp))
        stage1 = Stage1Dataset(root, progress=False)
        ix, st = stage1.index, stage1.stats
        stage2 = Stage2Dataset(root, index=ix, stats=st, tactile_source="canvas")
        raw1 = Stage1Dataset(root, index=ix, stats=st, tactile="raw")
        raw2 = Stage2Dataset(root, index=ix, stats=st, tactile_source="canvas", tactile="raw")
        plains: list[tuple[str, Any]] = [("plain pyav", _plain(root, ix.canvas_key, ix.fps, "pyav"))]
        if _torchcodec_loads():
            plains.append(("plain torchcodec", _plain(root, ix.canvas_key, ix.fps, "torchcodec")))
        else:
            env = torchcodec_env(Path(tmp))
            if env is not None:
                print("torchcodec: each run in a fresh process, PyAV's FFmpeg libraries on LD_LIBRARY_PATH")
                plains.append(("plain torchcodec", PlainInSubprocess(root, "torchcodec", env)))
        order = np.random.default_rng(0).permutation(len(stage1))[: args.samples].tolist()
        print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()), flush=True)
        rows: dict[str, dict[int, float]] = {}
        cpu: dict[str, dict[int, float]] = {}
        by_round: dict[str, list[float]] = {}  # each round's best rate over the worker counts
        for rnd in range(args.rounds):  # interleaved rounds: robust to load spikes
            pairs: list[tuple[str, Any, Any]] = [
                ("Stage1 raw", raw1, collate),
                ("Stage1 stress", stage1, collate),
                ("Stage2 raw", raw2, collate),
                ("Stage2 stress", stage2, collate),
            ]
            if rnd % 2:  # stress first in odd rounds: a drift in the machine's speed cancels out
                pairs = [pairs[1], pairs[0], pairs[3], pairs[2]]
            measured = [(name, plain, None) for name, plain in plains] if rnd < args.plain_rounds else []
            for workers in (0, 2):
                for name, ds, fn in (*measured, *pairs):
                    if isinstance(ds, PlainInSubprocess):
                        rate, ms = ds.throughput(order, workers)
                    else:
                        rate, ms = throughput(ds, order, workers, fn)
                    rows.setdefault(name, {})
                    cpu.setdefault(name, {})
                    rows[name][workers] = max(rows[name].get(workers, 0.0), rate)
                    runs = by_round.setdefault(name, [])
                    if len(runs) <= rnd:
                        runs.append(0.0)
                    runs[rnd] = max(runs[rnd], rate)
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
        for name in (k for k in rows if k.startswith("plain")):
            base = max(rows[name].values())
            print(
                f"vs {name}: Stage1 stress {max(rows['Stage1 stress'].values()) / base:.2f}x, "
                f"Stage2 stress {max(rows['Stage2 stress'].values()) / base:.2f}x"
            )
        print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
        best = {name: max(r.values()) for name, r in rows.items()}
        least_cpu = {name: min(c.values()) for name, c in cpu.items()}
        plain_best = max(v for k, v in best.items() if k.startswith("plain"))
        per_frame = sum(a.nbytes for a in (ix.state, ix.action, ix.timestamp))
        print(f"episodes {len(ix.episodes)}, frames {len(stage1)}, samples per run {len(order)}")
        ok = True
        for stage in ("Stage1", "Stage2"):
            # The target is judged on the median over rounds of the ratio within each round
            # (raw and stress measured seconds apart): a best-of-rounds ratio pairs
            # each configuration's luckiest round, which on a shared VM can be 10% apart.
            ratios = np.array(by_round[f"{stage} raw"]) / np.array(by_round[f"{stage} stress"])
            paired = float(np.median(ratios))
            print(f"{stage}: stress/raw time per sample by round: {', '.join(f'{r:.2f}' for r in ratios)}")
            cost = best[f"{stage} raw"] / best[f"{stage} stress"]
            vs_raw = best[f"{stage} raw"] / plain_best
            vs_stress = best[f"{stage} stress"] / plain_best
            print(
                f"{stage}: stress time/sample {paired:.2f}x raw, median of the rounds' ratios (target "
                f"<= 1.25x; best of rounds {cost:.2f}x; CPU time/sample "
                f"{least_cpu[f'{stage} stress'] / least_cpu[f'{stage} raw']:.2f}x); raw {vs_raw:.2f}x, "
                f"stress {vs_stress:.2f}x the best plain path (target >= 1.5x)"
            )
            ok = ok and paired <= 1.25 and min(vs_raw, vs_stress) >= 1.5
        print(f"index memory: {per_frame / len(stage1):.0f} bytes per frame; no video held between samples")
        reference_figure(stage1)
        configs = {"Stage1 raw": raw1, "Stage1 stress": stage1, "Stage2 raw": raw2, "Stage2 stress": stage2}
        bytes_figure(configs, order[0])
        source_figure(stage1)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"peak RSS of this process: {rss:.0f} MiB")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
