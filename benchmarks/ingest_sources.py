"""MCAP and bag sources vs the folder source: reading and decoding the same session.

Records a synthetic session in the folder layout, exports it with every camera as video
packets (the same bytes of video as the folder's MP4s: H.264 RGB, H.265 tactile) to MCAP
(Foxglove protobuf; ROS 2 CDR), a ROS 1 bag and ROS 2 bags (sqlite3, MCAP storage), then, in
the same run and interleaved, times what ingest asks of a reader for every episode: the three
numeric tables, the frame times of the five cameras and every decoded frame of every camera.

Prints each source's time as a ratio of the folder source's (target: <= 1.3x). Usage:
``.venv/bin/python benchmarks/ingest_sources.py [--size 480x640] [--episodes 2] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

TABLES = {
    "folder": ("observation.state.joint_position", "observation.state.eef_pose", "actions.eef_pose"),
    "messages": ("/joint_states", "/eef_pose", "/actions/eef_pose"),
}


def _workload(root: Path, options: dict | None) -> int:
    """Read every episode as ingest does; return the number of frames decoded."""
    from tacdata.sources import StreamKind, open_episodes
    from tacdata.sources.folder import FolderEpisode

    frames = 0
    for ep in open_episodes(root, options):
        for name in TABLES["folder" if isinstance(ep, FolderEpisode) else "messages"]:
            ep.read_table(name)
        for info in ep.streams():
            if info.kind is StreamKind.TABLE:
                continue
            ep.frame_times_ns(info.name)
            frames += sum(1 for _ in ep.iter_frames(info.name))
    return frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="480x640", help="camera and tactile size HxW")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3, help="timed rounds (best of)")
    parser.add_argument("--keep", type=Path, default=None, help="work folder to keep (default: temporary)")
    args = parser.parse_args(argv)
    h, w = (int(v) for v in args.size.split("x"))
    from tacdata.synth import SynthConfig, record_session
    from tacdata.synth.export_mcap import export_mcap
    from tacdata.synth.export_rosbag import export_rosbag

    work = args.keep or Path(tempfile.mkdtemp(prefix="tacdata-bench-sources-"))
    session = work / "folder"
    if not session.exists():
        print(f"recording {args.episodes} episodes at {w}x{h} ...", flush=True)
        record_session(
            session,
            SynthConfig(
                tasks=("plug",), episodes=args.episodes, seed=1, rgb_size=(h, w), tactile_size=(h, w)
            ),
            workers=2,
        )
    exports: dict[str, Callable[[Path], object]] = {
        "mcap protobuf": lambda o: export_mcap(session, o, encoding="protobuf", images="packets"),
        "mcap ros2": lambda o: export_mcap(session, o, encoding="ros2", images="packets"),
        "rosbag1": lambda o: export_rosbag(session, o, ros_version=1, images="packets"),
        "rosbag2 sqlite3": lambda o: export_rosbag(session, o, ros_version=2, images="packets"),
        "rosbag2 mcap": lambda o: export_rosbag(session, o, ros_version=2, storage="mcap", images="packets"),
    }
    roots = {"folder": session}
    for name, fn in exports.items():
        out = work / name.replace(" ", "_")
        if not out.exists():
            fn(out)
        roots[name] = out
    best: dict[str, float] = {}
    frames: dict[str, int] = {}
    for _ in range(args.repeat):
        for name, root in roots.items():
            t0 = time.perf_counter()
            frames[name] = _workload(root, None)
            best[name] = min(best.get(name, float("inf")), time.perf_counter() - t0)
    base = best["folder"]
    print(
        f"read + decode {frames['folder']} frames ({args.episodes} episodes, 5 cameras, {w}x{h}), best of "
        f"{args.repeat}:"
    )
    worst = 0.0
    for name, seconds in best.items():
        ratio = seconds / base
        worst = max(worst, ratio)
        flag = "" if name == "folder" or ratio <= 1.3 else "  (over the 1.3x target)"
        print(f"  {name:<16} {seconds:7.2f} s  {ratio:5.2f}x folder  frames {frames[name]}{flag}")
    if any(f != frames["folder"] for f in frames.values()):
        print("frame counts differ between sources", file=sys.stderr)
        return 1
    return 0 if worst <= 1.3 else 1


if __name__ == "__main__":
    sys.exit(main())
