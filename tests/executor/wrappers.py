"""Executors that misbehave on purpose: kill their worker once, or crash the driver."""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Generator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from tacdata.executor import Executor
from tacdata.executor.progress import ProgressSink

T = TypeVar("T")
R = TypeVar("R")


def episode_of(item: Any) -> str:
    """Episode id of an ingest ``Job`` or a phases ``EpisodeJob``."""
    return item.episode if hasattr(item, "episode") else item.reader.episode_id


class KillOnce:
    """Runs ``fn`` but SIGKILLs its own worker the first time it meets a victim episode.

    ``victims`` maps an episode id to ``before`` (die before the work) or ``after`` (die once
    the work is on disk but before the result is returned). A marker file per episode in
    ``markers`` makes the retry run normally.
    """

    def __init__(self, fn: Callable[[Any], Any], markers: Path, victims: dict[str, str]) -> None:
        self.fn, self.markers, self.victims = fn, markers, victims

    def __call__(self, item: Any) -> Any:
        ep = episode_of(item)
        when = self.victims.get(ep)
        marker = self.markers / ep.replace("/", "_")
        first = False
        if when is not None:
            try:
                marker.open("x").close()
                first = True
            except FileExistsError:
                pass
        if first and when == "before":
            os.kill(os.getpid(), signal.SIGKILL)
        result = self.fn(item)
        if first and when == "after":
            os.kill(os.getpid(), signal.SIGKILL)
        return result


class Probe:
    """Runs ``fn`` and notes, per episode, whether its staged episode was on disk beforehand."""

    def __init__(self, fn: Callable[[Any], Any], log: Path) -> None:
        self.fn, self.log = fn, log

    def __call__(self, item: Any) -> Any:
        staged = item.folder / "staged.pkl"
        before = staged.stat().st_mtime_ns if staged.exists() else None
        result = self.fn(item)
        after = staged.stat().st_mtime_ns if staged.exists() else None
        reused = before is not None and before == after
        (self.log / episode_of(item).replace("/", "_")).write_text("reused" if reused else "staged")
        return result


class DriverCrashError(Exception):
    """Stands in for the driver dying mid-run."""


class Wrapped(Executor):
    """``inner`` with each task wrapped by ``wrap``; :class:`DriverCrashError` after ``crash_after``."""

    def __init__(
        self,
        inner: Executor,
        wrap: Callable[[Callable[[Any], Any]], Callable[[Any], Any]] = lambda fn: fn,
        crash_after: int | None = None,
    ) -> None:
        self.inner, self.wrap, self.crash_after = inner, wrap, crash_after
        self.name = inner.name

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_progress: ProgressSink | None = None
    ) -> Generator[R, None, None]:
        """The inner executor's results, possibly cut short."""
        for i, result in enumerate(self.inner.map(self.wrap(fn), items, on_progress=on_progress)):
            if self.crash_after is not None and i == self.crash_after:
                raise DriverCrashError(f"driver crashed after {i} episodes")
            yield result
