"""``tacdata view`` benchmark: logging an episode as video packets vs as decoded images.

Records a 1-minute and a 2-minute synthetic episode (1800 and 3600 control steps at 30 Hz,
five cameras), then, in the same run:

1. logs the 1-minute episode to an .rrd with ``tacdata.view.view`` (video packets, no decode);
2. the baseline: the same episode with every frame of every video decoded and logged as
   ``rr.Image`` (what a viewer without packet support does), plus the same tables;
3. peak memory (``ru_maxrss`` of a fresh subprocess) of ``view`` on the 1- and 2-minute
   episodes, to show it does not grow with episode length.

Prints the speed-up (target >= 5x) and the memory ratio (target ~1). Usage:
``.venv/bin/python benchmarks/view.py [--size 240x320] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

_LENGTHS_S = (60, 120)


def _preset(seconds: int) -> str:
    """Register a one-object task that lasts about ``seconds`` (approach, long hold, retreat)."""
    from tacdata.synth import PRESETS, TaskPreset

    name = f"bench{seconds}"
    base = PRESETS["plug"]
    PRESETS[name] = TaskPreset(
        name=name,
        instruction=f"{base.instruction} ({seconds} s benchmark episode)",
        objects=1,
        object_width_mm=base.object_width_mm,
        approach_s=(seconds * 0.3, seconds * 0.3),
        hold_s=(seconds * 0.55, seconds * 0.55),
        between_s=(0.0, 0.0),
        post_s=(seconds * 0.1, seconds * 0.1),
        reopen_mm=(0.0, 0.0),
        imprint=base.imprint,
        shear_px=base.shear_px,
    )
    return name


def record(root: Path, seconds: int, size: tuple[int, int]) -> Path:
    """Record one synthetic episode of about ``seconds`` and return its folder."""
    from tacdata.synth import SynthConfig, record_session

    out = root / f"raw_{seconds}s"
    if not out.exists():
        config = SynthConfig(
            tasks=(_preset(seconds),), episodes=1, seed=seconds, rgb_size=size, tactile_size=size
        )
        record_session(out, config)
    return next(p for p in out.rglob("episode_*") if p.is_dir())


def warm_up() -> None:
    """Import what both paths use, so neither pays the first-import cost inside its timing."""
    import pandas  # noqa: F401  (rerun converts strings through it)
    import rerun  # noqa: F401

    import tacdata.view.log
    import tacdata.view.raw  # noqa: F401


def log_packets(episode: Path, rrd: Path) -> float:
    """Seconds to log the episode with ``tacdata.view.view`` (no phase analysis)."""
    from tacdata.view import view

    t = time.perf_counter()
    view(episode, save=rrd, phases=False)
    return time.perf_counter() - t


def log_images(episode: Path, rrd: Path) -> float:
    """Seconds for the baseline: decode every frame of every video and log it as ``rr.Image``."""
    import rerun as rr

    from tacdata.sources import StreamKind, open_episodes
    from tacdata.video import iter_decoded
    from tacdata.view.raw import log_raw_episode

    t = time.perf_counter()
    reader = next(iter(open_episodes(episode)))
    rec = rr.RecordingStream("tacdata-bench", recording_id="images")
    rec.save(rrd)
    control = reader.read_table("observation.state.joint_position").time_ns
    _log_tables_only(rec, reader, log_raw_episode)
    for info in reader.streams():
        if info.kind is StreamKind.TABLE:
            continue
        times = reader.frame_times_ns(info.name)
        for f in iter_decoded(info.path):
            rec.set_time("frame_index", sequence=f.index)
            rec.set_time("timestamp", duration=np.timedelta64(int(times[f.index] - control[0]), "ns"))
            rec.log(f"{info.kind.value}/{info.name}", rr.Image(f.image))
    rec.flush()
    rec.disconnect()
    return time.perf_counter() - t


def _log_tables_only(rec: object, reader: object, log_raw_episode: object) -> None:
    """The same tables and documents as ``view`` logs, without any video stream."""
    from tacdata.sources import StreamKind

    class _TablesOnly:
        def __getattr__(self, name: str) -> object:
            return getattr(reader, name)

        def streams(self) -> list:
            return [s for s in reader.streams() if s.kind is StreamKind.TABLE]

    log_raw_episode(rec, _TablesOnly())


def peak_memory(episode: Path, rrd: Path) -> dict[str, float]:
    """Peak RSS (MiB) of a fresh process that only imports vs one that logs the episode."""
    # VmHWM, not ru_maxrss: ru_maxrss survives exec and would report the parent's peak
    code = (
        "import sys; from pathlib import Path; import pandas, tacdata.view.raw, tacdata.view.log; "
        "hwm = lambda: next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmHWM')); "
        "base = hwm(); view = tacdata.view.log.view; "
        "view(Path(sys.argv[1]), save=Path(sys.argv[2]), phases=False); "
        "print(base / 1024, hwm() / 1024)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(episode), str(rrd)], check=True, capture_output=True, text=True
    ).stdout.split()
    return {"after_import_mib": float(out[-2]), "peak_mib": float(out[-1])}


def _frames(episode: Path) -> int:
    return sum(1 for _ in (episode / "observation.state.joint_position" / "data.csv").open()) - 1


def main() -> int:
    """Run the benchmark and print its figures (and a JSON line for BENCHMARKS.md)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="240x320", help="camera and tactile size HxW")
    parser.add_argument("--keep", type=Path, default=None, help="keep recordings in this folder")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory(prefix="tacdata-bench-view-") as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        episodes = {s: record(root, s, size) for s in _LENGTHS_S}
        print(
            f"recorded {', '.join(f'{_frames(e)} steps' for e in episodes.values())} "
            f"in {time.perf_counter() - t:.0f} s"
        )
        memory = {s: peak_memory(e, Path(tmp) / f"mem{s}.rrd") for s, e in episodes.items()}
        warm_up()
        one = episodes[_LENGTHS_S[0]]
        packets_rrd, images_rrd = Path(tmp) / "packets.rrd", Path(tmp) / "images.rrd"
        cold_s = log_packets(one, packets_rrd)  # first call pays one-off lazy initialisation
        packets_s = min(log_packets(one, packets_rrd) for _ in range(2))
        images_s = log_images(one, images_rrd)
        sizes = (packets_rrd.stat().st_size / 2**20, images_rrd.stat().st_size / 2**20)
        images_rrd.unlink()
        print(f"1-minute episode ({_frames(one)} steps, 5 videos at {args.size}):")
        print(
            f"  view (video packets)         {packets_s:7.2f} s   rrd {sizes[0]:8.1f} MiB"
            f"  (first call {cold_s:.2f} s)"
        )
        print(f"  decode + rr.Image baseline   {images_s:7.2f} s   rrd {sizes[1]:8.1f} MiB")
        print(f"  speed-up                     {images_s / packets_s:7.1f}x  (target >= 5x)")
        print(f"  speed-up vs first call       {images_s / cold_s:7.1f}x")
        for s, m in memory.items():
            print(
                f"  peak RSS, {s:3d} s episode      {m['peak_mib']:7.0f} MiB"
                f" (after imports {m['after_import_mib']:.0f})"
            )
        grow = memory[_LENGTHS_S[1]]["peak_mib"] / memory[_LENGTHS_S[0]]["peak_mib"]
        print(f"  peak RSS 2-min / 1-min       {grow:7.2f}   (target ~1: independent of length)")
        print(
            json.dumps(
                {
                    "size": args.size,
                    "frames": _frames(one),
                    "view_s": round(packets_s, 3),
                    "view_first_call_s": round(cold_s, 3),
                    "images_s": round(images_s, 3),
                    "speedup": round(images_s / packets_s, 2),
                    "peak_mib": {s: round(m["peak_mib"]) for s, m in memory.items()},
                    "memory_ratio": round(grow, 3),
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
