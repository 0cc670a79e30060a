"""Log one raw episode (any :class:`EpisodeReader`) to a rerun recording.

Tables go column-wise onto the control clock; each video keeps its own capture times and
sits on the control step nearest each frame; the alignment of every stream to the control
clock is reported in the episode's metadata document.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from tacdata.errors import SourceError, TacdataError
from tacdata.schema import RigSchema, default_schema
from tacdata.sources.base import EpisodeReader, StreamInfo, StreamKind, Table
from tacdata.video.decode import count_frames
from tacdata.view.document import log_documents, markdown_table
from tacdata.view.episode import PLOTS, TACTILE, VISUAL, EpisodeLog
from tacdata.view.plots import raw_plots
from tacdata.view.series import PlotSpec, log_plots
from tacdata.view.timeline import SampleTimes, nearest_ticks
from tacdata.view.video import VideoLog, VideoMethod, log_images, log_packets, log_video

__all__ = ["log_raw_episode"]
_VIDEO_SUFFIXES = (".mp4", ".mov", ".m4v")


def log_raw_episode(
    rec: rr.RecordingStream,
    reader: EpisodeReader,
    *,
    schema: RigSchema | None = None,
    prefer: VideoMethod | None = None,
    hevc_to_av1: bool = False,
) -> EpisodeLog:
    """Log every stream of ``reader`` on ``rec`` and return what was logged.

    Args:
        rec: The recording (one per episode).
        reader: The episode.
        schema: The rig schema: which table is the control clock, the gripper, the features
            to plot and the view names (default: the shipped Flexiv + InTac folder schema).
        prefer: Force a video method where possible.
        hevc_to_av1: Re-encode HEVC videos (files and message packets) to AV1.
    """
    schema = schema or default_schema()
    meta = reader.metadata()
    streams = reader.streams()
    tables = {s.name: reader.read_table(s.name) for s in streams if s.kind is StreamKind.TABLE}
    clock = schema.streams[schema.clock.stream].key if schema.clock.stream in schema.streams else None
    timed = dict(tables)
    if clock is not None and schema.clock_kind not in (None, StreamKind.TABLE):
        # a camera-only rig's clock is its clock camera's frames, as in ingest
        frames_ns = reader.frame_times_ns(clock)
        if frames_ns is not None and len(frames_ns):
            timed[clock] = Table(name=clock, path=Path(reader.root), columns={}, time_ns=frames_ns)
    control_ns, fps = _control_clock(timed, clock, meta, reader.episode_id)
    t0 = int(control_ns[0]) if control_ns is not None else 0
    frames = len(control_ns) if control_ns is not None else 0
    log = EpisodeLog(episode=reader.episode_id, frames=frames, fps=fps, instruction=_instruction(meta))
    if control_ns is not None:
        log.clock = SampleTimes(np.arange(frames, dtype=np.int64), control_ns.astype(np.int64) - t0)
    log.series += _log_tables(rec, tables, control_ns, t0, fps, raw_plots(schema), log)
    names = {spec.key: spec.name for spec in schema.streams.values()}
    rows = []
    for info in streams:
        if info.kind is StreamKind.TABLE:
            continue
        root = TACTILE if info.kind is StreamKind.TACTILE else VISUAL
        entity = f"{root}/{names.get(info.name, info.name.strip('/'))}"
        try:
            video, row = _log_stream(rec, reader, info, entity, control_ns, t0, fps, prefer, hevc_to_av1)
        except TacdataError as exc:  # one stream the viewer cannot decode does not hide the others
            log.unshown[info.name] = exc.message
            log.notes.append(f"{info.name}: not shown: {exc.message}")
            continue
        log.videos.append(video)
        rows.append(row)
        if video.samples != video.frames_in_file:
            log.notes.append(
                f"{info.name}: {video.frames_in_file} frames in the video but {video.samples} logged "
                "(timestamps.csv has a different number of rows)"
            )
    _log_metadata(rec, reader, log, rows, meta)
    return log


def _instruction(meta: dict[str, Any]) -> str:
    for key in ("language_instruction", "instruction", "task"):
        if isinstance(value := meta.get(key), str):
            return value
    return ""


def _control_clock(
    tables: dict[str, Table], control: str | None, meta: dict[str, Any], episode: str
) -> tuple[np.ndarray | None, float]:
    """Row times of the control table (or the first timed table) and the control rate."""
    ordered = sorted(tables.values(), key=lambda t: t.name != control)
    clock = next((t.time_ns for t in ordered if t.time_ns is not None and len(t.time_ns)), None)
    fps = meta.get("fps")
    if not isinstance(fps, int | float) or fps <= 0:
        if clock is not None and len(clock) > 1:
            fps = 1e9 / float(np.median(np.diff(clock)))
        else:
            fps = 30.0
    if clock is None and ordered:
        n = len(ordered[0])
        clock = SampleTimes.regular(n, fps).time_ns
    if clock is not None and np.any(np.diff(clock) < 0):
        raise SourceError(
            "control table times go backwards; sort the rows by time", episode=episode, stream=control
        )
    return clock, float(fps)


def _table_times(table: Table, control_ns: np.ndarray | None, t0: int, fps: float) -> SampleTimes:
    if table.time_ns is None or control_ns is None:
        return SampleTimes.regular(len(table), fps)
    ticks = nearest_ticks(control_ns, table.time_ns)
    return SampleTimes(ticks, table.time_ns.astype(np.int64) - t0)


def _log_tables(
    rec: rr.RecordingStream,
    tables: dict[str, Table],
    control_ns: np.ndarray | None,
    t0: int,
    fps: float,
    plots: list[PlotSpec],
    log: EpisodeLog,
) -> list[str]:
    sources = {name: (t.columns, _table_times(t, control_ns, t0, fps)) for name, t in tables.items()}
    return log_plots(rec, sources, plots, other_root=f"{PLOTS}/other", extents=log.extents)


def _log_stream(
    rec: rr.RecordingStream,
    reader: EpisodeReader,
    info: StreamInfo,
    entity: str,
    control_ns: np.ndarray | None,
    t0: int,
    fps: float,
    prefer: VideoMethod | None,
    hevc_to_av1: bool,
) -> tuple[VideoLog, list[str]]:
    frame_ns = reader.frame_times_ns(info.name)
    path = Path(info.path)
    if frame_ns is None:
        n = info.frames or (
            count_frames(path, stream=info.name, episode=reader.episode_id) if path.is_file() else 0
        )
        times = SampleTimes.regular(n, fps)
    elif control_ns is None:
        times = SampleTimes(np.arange(len(frame_ns), dtype=np.int64), frame_ns - int(frame_ns[0]))
    else:
        times = SampleTimes(nearest_ticks(control_ns, frame_ns), frame_ns.astype(np.int64) - t0)
    if path.suffix.lower() in _VIDEO_SUFFIXES and path.is_file():
        video = log_video(
            rec,
            entity,
            path,
            times,
            prefer=prefer,
            episode=reader.episode_id,
            stream=info.name,
            hevc_to_av1=hevc_to_av1,
        )
    else:  # packets from the reader (MCAP, bags), or frames decoded through it
        video = _log_from_reader(rec, reader, info, entity, times, prefer, hevc_to_av1)
    return video, _alignment_row(info.name, video, times, frame_ns, control_ns, t0)


def _log_from_reader(
    rec: rr.RecordingStream,
    reader: EpisodeReader,
    info: StreamInfo,
    entity: str,
    times: SampleTimes,
    prefer: VideoMethod | None,
    hevc_to_av1: bool,
) -> VideoLog:
    """Video packets where the reader has them (``iter_packets``, H.264/H.265), else decoded frames.

    HEVC packets with ``hevc_to_av1`` are decoded through the reader and re-encoded to AV1.
    """
    packets = getattr(reader, "iter_packets", None)
    if packets is not None and prefer in (None, VideoMethod.STREAM):
        stream = iter(packets(info.name))
        try:
            first = next(stream)
        except SourceError:  # images, or a codec that is not H.264/H.265
            first = None
        except StopIteration:
            return VideoLog(entity, VideoMethod.STREAM, info.codec or "?", 0, 0)
        if first is not None and first.codec == "hevc" and hevc_to_av1:
            from tacdata.view.reencode import log_av1

            n = log_av1(rec, entity, (f.image for f in reader.iter_frames(info.name)), times)
            return VideoLog(entity, VideoMethod.AV1, first.codec, n, info.frames or n)
        if first is not None:
            samples = (p.data for p in itertools.chain([first], stream))
            n = log_packets(rec, entity, first.codec, samples, times)
            return VideoLog(entity, VideoMethod.STREAM, first.codec, n, info.frames or n)
    images = (f.image for f in reader.iter_frames(info.name))
    n = log_images(rec, entity, images, times)
    return VideoLog(entity, VideoMethod.IMAGE, info.codec or "?", n, info.frames or n)


def _alignment_row(
    name: str,
    video: VideoLog,
    times: SampleTimes,
    frame_ns: np.ndarray | None,
    control_ns: np.ndarray | None,
    t0: int,
) -> list[str]:
    n = video.samples
    rows = "-" if frame_ns is None else str(len(frame_ns))
    if frame_ns is None or control_ns is None or n == 0:
        return [name, video.codec, video.method.value, str(video.frames_in_file), rows, "-", "-", "-"]
    ticks = times.frame_index[:n]
    ticks_in = ticks[ticks < len(control_ns)]
    err_ms = (frame_ns[: len(ticks_in)] - control_ns[ticks_in]) / 1e6
    missing = len(control_ns) - len(np.unique(ticks_in))
    return [
        name,
        video.codec,
        video.method.value,
        str(video.frames_in_file),
        rows,
        str(missing),
        f"{np.median(err_ms):+.2f}",
        f"{np.abs(err_ms).max():.2f}",
    ]


def _log_metadata(
    rec: rr.RecordingStream,
    reader: EpisodeReader,
    log: EpisodeLog,
    rows: list[list[str]],
    meta: dict[str, Any],
) -> None:
    root = Path(reader.root)
    files = []
    for p in reader.source_files():
        try:
            files.append(Path(p).relative_to(root).as_posix())
        except ValueError:
            files.append(str(p))
    header = ["stream", "codec", "logged as", "frames", "timestamps", "steps without frame"]
    header += ["median offset (ms)", "max offset (ms)"]
    sections = {
        "episode": f"- id: `{log.episode}`\n- source: `{root}`\n- control steps: {log.frames} "
        f"at {log.fps:.2f} Hz ({log.frames / log.fps if log.fps else 0:.2f} s)",
        "alignment to the control clock": markdown_table(header, rows),
        "source files": "\n".join(f"- `{f}`" for f in files),
    }
    if log.notes:
        sections["notes"] = "\n".join(f"- {n}" for n in log.notes)
    log_documents(
        rec, title=f"episode {log.episode}", instruction=log.instruction, sections=sections, metadata=meta
    )
