"""The one interface ingest and phases map their per-episode tasks through."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Generator, Sequence
from types import TracebackType
from typing import TypeVar

from tacdata.executor.progress import ProgressSink

__all__ = ["Executor"]

T = TypeVar("T")
R = TypeVar("R")


class Executor(ABC):
    """Maps a picklable per-episode task over items and yields the results in input order.

    A task must write anything large (videos, staged episodes) to the filesystem itself and
    return something small: results travel back to the driver.
    """

    #: Name shown to users (``local``, ``ray``).
    name: str = "executor"

    @abstractmethod
    def map(
        self, fn: Callable[[T], R], items: Sequence[T], *, on_progress: ProgressSink | None = None
    ) -> Generator[R, None, None]:
        """``fn(item)`` for every item, yielded in the order of ``items``.

        Closing the iterator early cancels work not started yet. ``on_progress`` is called, in
        the calling thread, with each event a task passes to
        :func:`tacdata.executor.progress.report` (as they happen, or when the task finishes
        where the executor cannot carry them sooner).
        """

    def close(self) -> None:  # noqa: B027 (optional hook: most executors hold nothing)
        """Release workers or the cluster connection this executor started."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
