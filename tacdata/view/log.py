"""``view``: log episodes of a raw session or a tacdata dataset to rerun.

One rerun recording per episode (application ``tacdata``, recording id ``<source>/<episode>``)
so the viewer lists episodes side by side; all share the default blueprint.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import rerun as rr

from tacdata.dataset.format import is_dataset
from tacdata.errors import SourceError, TacdataError
from tacdata.modes import HevcMode
from tacdata.outpath import output_file
from tacdata.view.blueprint import build_blueprint
from tacdata.view.episode import EpisodeLog
from tacdata.view.video import VideoMethod

if TYPE_CHECKING:
    from tacdata.canvas import CanvasLayout
    from tacdata.schema import RigSchema
    from tacdata.sources.base import EpisodeReader
    from tacdata.view.dataset import DatasetSource

__all__ = ["APPLICATION_ID", "HevcMode", "is_dataset", "view"]

APPLICATION_ID = "tacdata"
_DEFAULT_GRPC_PORT = 9876


def view(
    source: Path,
    episodes: Sequence[int] | None = None,
    *,
    save: Path | None = None,
    serve: bool = False,
    spawn: bool = False,
    prefer: VideoMethod | None = None,
    phases: bool = True,
    schema: RigSchema | None = None,
    grpc_port: int = _DEFAULT_GRPC_PORT,
    web_port: int | None = None,
    progress: Callable[[EpisodeLog], None] | None = None,
    hevc: HevcMode | str = "auto",
    plot_window: float | None = None,
    on_unreadable: Callable[[TacdataError], None] | None = None,
) -> list[EpisodeLog]:
    """Log the chosen episodes of ``source`` to an ``.rrd`` file, a served viewer or a spawned one.

    Args:
        source: A raw session (folder, MCAP, bag: anything ``open_episodes`` reads) or a
            LeRobot dataset written by ``tacdata ingest``.
        episodes: Episode indices (raw: in discovery order; dataset: ``episode_index``);
            ``None`` logs the first episode.
        save: Write everything to this ``.rrd`` file (several episodes: several recordings).
        serve: Serve over gRPC and a web viewer; returns once everything is logged (the
            caller keeps the process alive).
        spawn: Start a native viewer and stream to it (the default when nothing is chosen).
        prefer: Force a video method where possible (``image`` is for benchmarks).
        phases: Log the phase analysis (tactile activity ``c_t``, keyframe drops, phases).
        schema: Rig schema of a raw source (clock, gripper, features, view names); default
            the shipped Flexiv + InTac folder schema. Datasets use the schema stored with them.
        grpc_port: Port of the spawned or served gRPC server.
        web_port: Port of the web viewer (``serve`` only; rerun's default when ``None``).
        progress: Called after each episode is logged.
        hevc: ``keep`` logs HEVC videos as they are (the native viewer plays them), ``av1``
            re-encodes them to AV1 for web viewers (most browsers cannot decode HEVC),
            ``auto`` is ``av1`` with ``serve`` and ``keep`` otherwise. Where HEVC is kept for
            a file or a web viewer, the episode's notes say so.
        plot_window: Seconds of every plot around the time cursor; ``None``: the episode.
        on_unreadable: Called with the error of each recording in a raw session folder that
            cannot be opened (a truncated or empty MCAP, a damaged bag); the others are
            viewed, their indices counting only them. ``None``: such a recording stops the
            call with its error, before any output.

    Raises:
        TacdataError: More than one of ``save``, ``serve``, ``spawn`` was given, or an episode
            index is out of range; source errors propagate with their context.
    """
    if sum((save is not None, serve, spawn)) > 1:
        raise TacdataError("choose one of save, serve or spawn")
    source = Path(source)
    if save is not None:
        save = output_file(Path(save), option="--save")
    if not source.exists():
        raise SourceError(f"source {source} does not exist; check the path", file=source)
    wanted = list(episodes) if episodes is not None else [0]
    mode = HevcMode(hevc)
    to_av1 = mode is HevcMode.AV1 or (mode is HevcMode.AUTO and serve)
    options = _Options(
        prefer=prefer, phases=phases, schema=schema, hevc_to_av1=to_av1, on_unreadable=on_unreadable
    )
    loggers = list(_episode_loggers(source, wanted, options))  # bad input fails before any output
    sink = _Sink(save=save, serve=serve, grpc_port=grpc_port, web_port=web_port)
    logs: list[EpisodeLog] = []
    with sink:
        for episode_id, log_one in loggers:
            rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"{source.name}/{episode_id}")
            sink.attach(rec)
            rec.send_recording_name(episode_id)
            log, layout = log_one(rec)
            if not to_av1 and (save is not None or serve):
                _note_hevc(log, serve=serve)
            rec.send_blueprint(build_blueprint(log, layout=layout, plot_window=plot_window))
            rec.flush()
            sink.detach(rec)
            logs.append(log)
            if progress is not None:
                progress(log)
    return logs


@dataclass(frozen=True)
class _Options:
    """How each episode is logged."""

    prefer: VideoMethod | None
    phases: bool
    schema: RigSchema | None
    hevc_to_av1: bool
    on_unreadable: Callable[[TacdataError], None] | None = None


def _note_hevc(log: EpisodeLog, *, serve: bool) -> None:
    """Say where the HEVC videos kept in a file or served to a browser do not play."""
    hevc = [v.entity for v in log.videos if v.codec == "hevc" and v.method is not VideoMethod.AV1]
    if not hevc:
        return
    where = "this web viewer" if serve else "a web viewer"
    log.notes.append(
        f"HEVC videos ({', '.join(hevc)}): the native viewer plays them (tacdata open); {where} in "
        "most browsers cannot decode HEVC: log them re-encoded with --hevc av1"
    )


def _episode_loggers(source: Path, wanted: list[int], options: _Options) -> Iterator[tuple[str, _Logger]]:
    """``(episode id, log function)`` for each wanted episode of a raw session or dataset."""
    if is_dataset(source):
        from tacdata.view.dataset import DatasetSource

        ds = DatasetSource(source)
        for index in wanted:
            ds.check_index(index)
        for index in wanted:
            yield ds.episode_id(index), _bind_dataset(ds, index, options)
        return
    from tacdata.schema import default_schema
    from tacdata.sources.discovery import discover, no_episodes_error

    # Discovered as ingest discovers them, with the schema's reader options (time sources,
    # episode marker): every stream is placed exactly as ingest places it.
    schema = options.schema or default_schema()
    found = discover(source, schema)
    for exc in found.failed:
        if options.on_unreadable is None:
            raise exc
        options.on_unreadable(exc)
    readers = found.readers
    if not readers:
        raise no_episodes_error(source, found, schema)
    for index in wanted:
        if not 0 <= index < len(readers):
            raise SourceError(
                f"episode {index} does not exist; the session has {len(readers)} episodes "
                f"(indices 0-{len(readers) - 1})",
                file=source,
            )
    for index in wanted:
        reader = readers[index]
        yield reader.episode_id, _bind_raw(reader, options, schema)


_Logger = Callable[[rr.RecordingStream], tuple[EpisodeLog, "CanvasLayout | None"]]


def _bind_raw(reader: EpisodeReader, options: _Options, schema: RigSchema) -> _Logger:
    from tacdata.view.raw import log_raw_episode

    def run(rec: rr.RecordingStream) -> tuple[EpisodeLog, CanvasLayout | None]:
        log = log_raw_episode(
            rec, reader, schema=schema, prefer=options.prefer, hevc_to_av1=options.hevc_to_av1
        )
        if options.phases:
            from tacdata.view.phases import log_phases

            log_phases(rec, reader, log, schema=schema)
        return log, None

    return run


def _bind_dataset(ds: DatasetSource, index: int, options: _Options) -> _Logger:
    def run(rec: rr.RecordingStream) -> tuple[EpisodeLog, CanvasLayout | None]:
        log = ds.log_episode(
            rec, index, prefer=options.prefer, phases=options.phases, hevc_to_av1=options.hevc_to_av1
        )
        return log, ds.layout

    return run


class _Sink:
    """Where recordings go: one ``.rrd`` file, a served gRPC + web viewer, or a spawned viewer."""

    def __init__(self, *, save: Path | None, serve: bool, grpc_port: int, web_port: int | None) -> None:
        self.save = Path(save) if save is not None else None
        self.serve = serve
        self.grpc_port = grpc_port
        self.web_port = web_port
        self._parts: list[Path] = []
        self._url: str | None = None

    def __enter__(self) -> _Sink:
        if self.save is not None:
            self.save.parent.mkdir(parents=True, exist_ok=True)
        elif not self.serve:
            from tacdata.view.viewer import spawn_viewer

            spawn_viewer(self.grpc_port)
            self._url = f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"
        return self

    def attach(self, rec: rr.RecordingStream) -> None:
        """Point a new recording at the sink (before anything is logged on it)."""
        if self.save is not None:
            part = self.save.with_name(f".{self.save.name}.part{len(self._parts)}")
            self._parts.append(part)
            rec.save(part)
        elif self._url is None:  # the first served recording starts the server
            self._url = rec.serve_grpc(grpc_port=self.grpc_port, server_memory_limit="50%")
            rr.serve_web_viewer(web_port=self.web_port, open_browser=False, connect_to=self._url)
        else:
            rec.connect_grpc(self._url)

    def detach(self, rec: rr.RecordingStream) -> None:
        """Flush and close a recording's file; served and spawned streams stay connected."""
        if self.save is not None:
            rec.flush()
            rec.disconnect()

    def __exit__(self, *exc: object) -> None:
        if self.save is None:
            return
        if exc[0] is None:
            self._concatenate()
        for part in self._parts:
            with contextlib.suppress(FileNotFoundError):
                part.unlink()

    def _concatenate(self) -> None:
        """RRD streams concatenate: one file holds every episode's recording."""
        self._wait_closed()
        assert self.save is not None
        if len(self._parts) == 1:
            self._parts[0].replace(self.save)
            return
        tmp = self.save.with_name(f".{self.save.name}.tmp")
        with tmp.open("wb") as out:
            for part in self._parts:
                with part.open("rb") as src:
                    while block := src.read(1 << 20):
                        out.write(block)
        tmp.replace(self.save)

    def _wait_closed(self) -> None:
        for part in self._parts:
            for _ in range(100):  # the file sink closes asynchronously
                if part.exists():
                    break
                time.sleep(0.02)
