"""Ingest's per-episode task: stage one planned episode, wherever an executor runs it.

:func:`stage_job` is what ingest maps over its jobs through a
:class:`~tacdata.executor.Executor` (local threads and processes, or Ray). It returns the
staged episode, or the episode's error as a value so that one bad episode does not stop the
others; progress goes to :func:`tacdata.executor.progress.report`.
"""

from __future__ import annotations

import shutil
import traceback
from dataclasses import dataclass
from pathlib import Path

from tacdata.dataset.provenance import SourceFile
from tacdata.diskfull import is_storage_full, storage_full_error
from tacdata.errors import TacdataError
from tacdata.executor.progress import Cancelled, report
from tacdata.ingest.episode import StagedEpisode, stage_episode
from tacdata.ingest.events import ProgressEvent
from tacdata.ingest.options import IngestOptions
from tacdata.schema import RigSchema
from tacdata.sources.base import EpisodeReader

__all__ = ["StageJob", "stage_job"]


@dataclass(frozen=True)
class StageJob:
    """One episode to stage (picklable: it travels to worker processes and Ray tasks).

    Attributes:
        order: Position of the episode among the run's sources.
        reader: The episode's reader.
        source_hash: Digest of its source files (resume key).
        files: Provenance of its source files.
        folder: Its staging folder (on a filesystem every worker shares).
    """

    order: int
    reader: EpisodeReader
    source_hash: str
    files: list[SourceFile]
    folder: Path


def stage_job(job: StageJob, *, schema: RigSchema, options: IngestOptions) -> StagedEpisode | TacdataError:
    """Stage ``job`` into its folder (or reuse a complete staging of the same sources).

    Returns the error instead of raising it, so that the run can report it and go on;
    an error tacdata did not expect becomes a :class:`TacdataError` naming the episode.
    """
    cached = StagedEpisode.load(job.folder)
    if cached is not None and cached.source_hash == job.source_hash:
        return cached
    if job.folder.exists():
        shutil.rmtree(job.folder)
    try:
        return stage_episode(
            job.reader,
            schema,
            options,
            job.folder,
            source_hash=job.source_hash,
            files=job.files,
            on_frames=lambda frames: report(ProgressEvent.staged_frames(frames)),
        )
    except TacdataError as exc:
        shutil.rmtree(job.folder, ignore_errors=True)
        return exc
    except Cancelled:  # nobody reads this episode any more
        shutil.rmtree(job.folder, ignore_errors=True)
        raise
    except Exception as exc:
        shutil.rmtree(job.folder, ignore_errors=True)
        if isinstance(exc, OSError) and is_storage_full(exc):  # stops the run: no episode is to blame
            return storage_full_error(exc, out=job.folder, episode=job.reader.episode_id)
        what = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return TacdataError(
            f"unexpected error while staging ({what}); please report it", episode=job.reader.episode_id
        )
