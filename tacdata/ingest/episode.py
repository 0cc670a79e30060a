"""Stage one episode: read, align, tile and encode it into a folder, touching no dataset.

:func:`stage_episode` is a pure per-episode task (inputs: a reader, the schema, the options
and a staging folder; output: a :class:`StagedEpisode` on disk), so the same task runs in
a process pool (``--workers``) or on Ray. The writer (:mod:`tacdata.ingest.writer`) appends
staged episodes to the dataset. Frames stream through: at most a few frames per stream are in
memory, never a whole video.
"""

from __future__ import annotations

import gc
import os
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.align import StreamAlignment, align_frames
from tacdata.canvas import compose
from tacdata.dataset.alignment_report import AlignmentReport, ClockReport
from tacdata.dataset.provenance import SourceFile
from tacdata.errors import SourceError, TacdataError
from tacdata.faults import fault_point
from tacdata.ingest.frames import FrameCursor
from tacdata.ingest.numeric import read_numeric
from tacdata.ingest.options import IngestOptions, TactileMode, VideoFeature, VideoKind
from tacdata.ingest.remux import CONTAINER_SUFFIXES, can_remux, remux
from tacdata.ingest.stats import VideoSampler
from tacdata.malloc import keep_freed_memory
from tacdata.schema import RigSchema, ViewSpec
from tacdata.sources.base import EpisodeReader, StreamInfo
from tacdata.sources.presence import require_streams
from tacdata.video.decode import count_frames
from tacdata.video.encode import VideoEncoder
from tacdata.video.ffmpeg_log import ffmpeg_quiet
from tacdata.video.scale import ScaleTo

__all__ = [
    "STAGED_FILE",
    "StagedEpisode",
    "StagedVideo",
    "plan_video_features",
    "resolve_task",
    "stage_episode",
]

STAGED_FILE = "staged.pkl"


@dataclass(frozen=True)
class StagedVideo:
    """One encoded (or remuxed) episode video waiting to be appended."""

    key: str
    path: Path
    frames: int
    mode: TactileMode  # re-encoded, or the source bitstream copied
    width: int
    height: int
    samples: Path


@dataclass(frozen=True)
class StagedEpisode:
    """Everything the writer needs to append one episode; lives in ``folder``."""

    source_id: str
    source_root: str
    source_hash: str
    files: list[SourceFile]
    task: str
    length: int
    features: dict[str, np.ndarray] = field(repr=False)
    videos: dict[str, StagedVideo]
    alignment: AlignmentReport
    warnings: list[str]
    folder: Path
    timings: dict[str, float] = field(default_factory=dict)

    def save(self) -> None:
        """Write ``staged.pkl`` last (atomically): a folder without it is incomplete."""
        tmp = self.folder / (STAGED_FILE + ".tmp")
        tmp.write_bytes(pickle.dumps(self))
        tmp.replace(self.folder / STAGED_FILE)

    @staticmethod
    def load(folder: Path) -> StagedEpisode | None:
        """A complete staged episode in ``folder``, or ``None``."""
        path = Path(folder) / STAGED_FILE
        if not path.is_file():
            return None
        try:
            staged = pickle.loads(path.read_bytes())
        except (pickle.UnpicklingError, EOFError, AttributeError, TypeError):
            return None
        if not isinstance(staged, StagedEpisode) or not _current_layout(staged):
            return None  # not a staging, or one an older tacdata wrote: stage it again
        files = [p for v in staged.videos.values() for p in (v.path, v.samples)]
        if not all(p.is_file() for p in files):
            return None
        return staged


def _current_layout(staged: StagedEpisode) -> bool:
    """Whether an unpickled staging has this version's typed records (older ones held dicts)."""
    return isinstance(staged.alignment, AlignmentReport) and all(
        isinstance(f, SourceFile) for f in staged.files
    )


def plan_video_features(schema: RigSchema, options: IngestOptions) -> list[VideoFeature]:
    """The dataset's video features: the canvas, then each view when ``view_features`` is on.

    A schema without a canvas stores every view as its own feature (``view_features`` implied).
    """
    features = []
    if schema.has_canvas:
        features.append(VideoFeature(schema.canvas_feature, VideoKind.CANVAS, "canvas", options.canvas_video))
    if options.view_features or not schema.has_canvas:
        for view in [*schema.visual_views, *schema.tactile_views]:
            kind = VideoKind.TACTILE if view.kind.value == "tactile" else VideoKind.VISUAL
            mode = options.tactile_mode if kind is VideoKind.TACTILE else TactileMode.ENCODE
            features.append(VideoFeature(view.feature_key, kind, view.name, options.settings_for(kind), mode))
    return features


def resolve_task(metadata: dict[str, Any], schema: RigSchema, *, episode: str) -> str:
    """The episode's task text from its metadata (or the schema's fixed text)."""
    spec = schema.task
    if spec.fixed is not None:
        return spec.fixed
    key = spec.metadata_key or ""
    value = metadata.get(key)
    if value is None:
        if spec.default is not None:
            return spec.default
        raise SourceError(
            f"metadata has no {key!r} (the schema's task.metadata_key); add it or set task.default",
            episode=episode,
            stream="metadata",
        )
    if not isinstance(value, str) or not value.strip():
        raise SourceError(f"metadata {key!r} must be a non-empty string, found {value!r}", episode=episode)
    return value.strip()


def stage_episode(
    reader: EpisodeReader,
    schema: RigSchema,
    options: IngestOptions,
    folder: Path,
    *,
    source_hash: str,
    files: list[SourceFile],
    on_frames: Callable[[int], None] | None = None,
) -> StagedEpisode:
    """Read, align, tile and encode one episode into ``folder`` and return what was staged.

    Raises:
        TacdataError: Any problem with the episode, with its id attached.
    """
    fault_point("ingest.stage")
    episode = reader.episode_id
    keep_freed_memory()  # per-frame buffers reused, not re-faulted from the kernel
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its whole config at info level
    ffmpeg_quiet()  # and never PyAV's Python log callback while decoders run in threads
    try:
        return _stage(reader, schema, options, Path(folder), source_hash, files, on_frames)
    except TacdataError as exc:
        raise exc.with_context(episode=episode) from exc.__cause__


def _stage(
    reader: EpisodeReader,
    schema: RigSchema,
    options: IngestOptions,
    folder: Path,
    source_hash: str,
    files: list[SourceFile],
    on_frames: Callable[[int], None] | None,
) -> StagedEpisode:
    episode = reader.episode_id
    folder.mkdir(parents=True, exist_ok=True)
    require_streams(reader, schema)  # a recording of another rig: say what it lacks, first
    task = resolve_task(reader.metadata(), schema, episode=episode)
    numeric = read_numeric(reader, schema)
    n = numeric.clock.n
    features = plan_video_features(schema, options)
    views = _needed_views(schema, features)
    infos = {s.name: s for s in reader.streams()}
    aligned = {v.name: _align(reader, schema, options, v, infos, numeric.clock) for v in views}
    warnings = [*_recovery(reader), *(w for a in aligned.values() for w in a.warnings)]
    copy: dict[str, Callable[[Path], object]] = {}
    for f in features:
        if f.kind is not VideoKind.TACTILE or f.mode is not TactileMode.COPY:
            continue
        view = schema.views[f.source]
        info = infos.get(view.key)
        why = "frames do not map 1:1 onto the control clock" if not aligned[view.name].one_to_one else None
        writer = None
        if why is None:
            writer, why = _copier(reader, info, view.key, fps=schema.fps, frames=n, episode=episode)
        if writer is not None:
            copy[f.key] = writer
        else:
            warnings.append(f"{f.key}: copy mode not possible ({why}); re-encoded with {f.encoding.codec}")
    stats = {f.key: VideoSampler(n) for f in features}
    sizes = _decode_sizes(schema, features, views) if _scale_in_decoder(options) else {}
    cursors = {
        v.name: FrameCursor(
            reader.iter_frames(v.key, size=sizes.get(v.name)),
            stream=v.key,
            episode=episode,
            expected=aligned[v.name].frames,
            threaded=options.decode_threads,
        )
        for v in views
    }
    timings = _encode_all(schema, features, views, aligned, cursors, stats, copy, folder, n, on_frames)
    videos: dict[str, StagedVideo] = {}
    for f in features:
        path = folder / f"{_safe(f.key)}.mp4"
        mode = TactileMode.ENCODE
        if f.key in copy:
            t0 = time.perf_counter()
            copy[f.key](path)
            timings[f"remux {f.key}"] = time.perf_counter() - t0
            mode = TactileMode.COPY
        got = count_frames(path, stream=f.key, episode=episode)
        if got != n:
            raise SourceError(
                f"encoded {got} frames for {n} control ticks; refusing to stage an episode that lost frames",
                episode=episode,
                stream=f.key,
                file=path,
            )
        h, w = stats[f.key].shape
        samples = stats[f.key].save(folder / f"{_safe(f.key)}.stats.npy")
        videos[f.key] = StagedVideo(f.key, path, n, mode, w, h, samples)
    staged = StagedEpisode(
        source_id=episode,
        source_root=str(Path(reader.root).resolve()),
        source_hash=source_hash,
        files=files,
        task=task,
        length=n,
        features=numeric.features,
        videos=videos,
        alignment=AlignmentReport(
            clock=ClockReport(
                stream=numeric.clock.stream,
                ticks=n,
                tolerance_ms=numeric.clock.tolerance_ns / 1e6,
                timestamps=numeric.clock.times_ns is not None,
            ),
            tables=numeric.reports,
            streams={a.stream: a.report() for a in aligned.values()},
        ),
        warnings=warnings,
        folder=folder,
        timings={k: round(v, 4) for k, v in timings.items()},
    )
    staged.save()
    return staged


def _copier(
    reader: EpisodeReader, info: StreamInfo | None, key: str, *, fps: int, frames: int, episode: str
) -> tuple[Callable[[Path], object] | None, str | None]:
    """How to write a stream's original bitstream without re-encoding, or why it cannot be.

    Container files (MP4 of the folder layout) are remuxed; message sources that record
    H.264/H.265 packets (``foxglove.CompressedVideo``) have their packets muxed directly.
    """
    if info is None:
        return None, "the stream is missing"
    if info.path.suffix.lower() in CONTAINER_SUFFIXES:
        why = can_remux(info.path)
        if why is not None:
            return None, why
        src = info.path
        return (lambda dst: remux(src, dst, fps=fps, frames=frames, stream=key, episode=episode)), None
    iter_packets = getattr(reader, "iter_packets", None)
    if iter_packets is None:
        return None, f"{info.path.name} holds decoded images, not a video bitstream"
    try:  # the reader refuses topics of images and codecs it cannot remux, with the reason
        packets = iter_packets(key)
        next(packets, None)
        packets.close()
    except TacdataError as exc:
        return None, exc.message
    from tacdata.sources.messages.remux import write_packets_mp4

    def write(dst: Path) -> int:
        try:
            return write_packets_mp4(iter_packets(key), dst, fps=fps, frames=frames, stream=key)
        except TacdataError as exc:
            raise exc.with_context(episode=episode) from exc.__cause__

    return write, None


def _encode_all(
    schema: RigSchema,
    features: list[VideoFeature],
    views: list[ViewSpec],
    aligned: dict[str, StreamAlignment],
    cursors: dict[str, FrameCursor],
    stats: dict[str, VideoSampler],
    copy: dict[str, Callable[[Path], object]],
    folder: Path,
    n: int,
    on_frames: Callable[[int], None] | None,
) -> dict[str, float]:
    """Step every tick: fetch each view's frame, tile the canvas, encode every feature.

    Returns seconds spent per stage (``decode wait``, ``compose``, ``encode <feature>``).
    """
    layout = schema.canvas_layout if schema.has_canvas else None
    canvas_buf = np.zeros((layout.height, layout.width, 3), dtype=np.uint8) if layout is not None else None
    encoders: dict[str, VideoEncoder] = {}
    timings: dict[str, float] = {"decode wait": 0.0, "compose": 0.0}
    timings.update({f"encode {f.key}": 0.0 for f in features if f.key not in copy})
    clock = time.perf_counter
    # The loop allocates a few objects per frame and frees them by reference counting; the
    # cyclic collector would walk every object of the lerobot/torch imports each time it ran.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for t in range(n):
            t0 = clock()
            images = {
                v.stream: cursors[v.name].get(int(aligned[v.name].source_index[t])).image for v in views
            }
            timings["decode wait"] += clock() - t0
            for f in features:
                if f.kind is VideoKind.CANVAS and layout is not None:
                    t0 = clock()
                    image = compose(layout, images, out=canvas_buf)
                    timings["compose"] += clock() - t0
                else:
                    image = images[schema.views[f.source].stream]
                stats[f.key].add(t, image)
                if f.key in copy:
                    continue
                t0 = clock()
                enc = encoders.get(f.key)
                if enc is None:
                    h, w = image.shape[:2]
                    path = folder / f"{_safe(f.key)}.mp4"
                    enc = encoders[f.key] = VideoEncoder(
                        path, width=w, height=h, fps=schema.fps, settings=f.encoding
                    )
                enc.write(image)
                timings[f"encode {f.key}"] += clock() - t0
            if on_frames is not None and (t + 1) % 30 == 0:
                on_frames(30)
        t0 = clock()
        for f in features:
            if f.key in encoders:
                encoders.pop(f.key).close()
                timings[f"encode {f.key}"] += clock() - t0
                t0 = clock()
    finally:
        if gc_was_enabled:
            gc.enable()
        for c in cursors.values():
            c.close()
        for enc in encoders.values():
            enc.close()
    if on_frames is not None and n % 30:
        on_frames(n % 30)
    return timings


def _scale_in_decoder(options: IngestOptions) -> bool:
    """Whether canvas views may be scaled by FFmpeg (its scaler keeps 4:2:0 chroma)."""
    return options.decoder_scaling and options.canvas_video.pix_fmt in CHROMA_420


def _decode_sizes(
    schema: RigSchema, features: list[VideoFeature], views: list[ViewSpec]
) -> dict[str, ScaleTo]:
    """Per view, the size its decoder should scale frames to, when only the canvas needs it.

    Scaling to the tile's cover size inside the decoder's RGB conversion (one FFmpeg pass, in
    the decode thread) replaces a full-size conversion plus a resize on the main thread, the
    largest per-tick cost of ingest. Views stored as their own feature keep full resolution.
    """
    full = {f.source for f in features if f.kind is not VideoKind.CANVAS}
    sizes: dict[str, ScaleTo] = {}
    if not schema.has_canvas:
        return sizes
    for v in views:
        tile = next((t for t in schema.canvas_layout.tiles if t.source == v.stream), None)
        if tile is not None and v.name not in full:
            sizes[v.name] = tile.scaled_size
    return sizes


#: Pixel formats whose chroma is subsampled 2x2: scaling in FFmpeg loses nothing they keep.
CHROMA_420 = frozenset({"yuv420p", "yuvj420p", "nv12", "yuv420p10le"})


def _needed_views(schema: RigSchema, features: list[VideoFeature]) -> list[ViewSpec]:
    names = [*schema.canvas.visual, *schema.canvas.tactile]
    names += [f.source for f in features if f.kind is not VideoKind.CANVAS and f.source not in names]
    return [schema.views[n] for n in names]


def _align(
    reader: EpisodeReader,
    schema: RigSchema,
    options: IngestOptions,
    view: ViewSpec,
    infos: dict[str, StreamInfo],
    clock: Any,
) -> StreamAlignment:
    episode = reader.episode_id
    times = reader.frame_times_ns(view.key)
    info = infos.get(view.key)
    n_frames: int | None = None
    if info is not None and info.path.suffix.lower() in CONTAINER_SUFFIXES:
        if not info.path.is_file():
            raise SourceError(
                "missing video file of camera stream", episode=episode, stream=view.key, file=info.path
            )
        n_frames = count_frames(info.path, stream=view.key, episode=episode)
    elif info is not None and info.frames is not None:
        n_frames = info.frames
    if n_frames is None:
        n_frames = len(times) if times is not None else 0
    if times is not None and len(times) != n_frames:
        raise SourceError(
            f"timestamps.csv has {len(times)} rows but the video has {n_frames} frames; "
            "they must describe the same frames (truncated video or stale timestamps?)",
            episode=episode,
            stream=view.key,
            file=info.path if info is not None else None,
        )
    tol = round(options.tolerance_s * 1e9) if options.tolerance_s is not None else clock.tolerance_ns
    max_hold = options.max_hold if options.max_hold is not None else schema.alignment.max_hold
    return align_frames(
        clock.times_ns,
        times,
        n_ticks=clock.n,
        n_frames=n_frames,
        tolerance_ns=tol,
        max_hold=max_hold,
        stream=view.key,
        episode=episode,
        index_fallback=schema.alignment.index_fallback,
    )


def _recovery(reader: EpisodeReader) -> list[str]:
    """What recovering a truncated recording cut (``truncated: recover``), for the provenance."""
    recovery = getattr(reader, "recovery", None)  # message sources only
    note = recovery() if recovery is not None else None
    return [note] if note else []


def _safe(key: str) -> str:
    return key.replace("/", "_")
