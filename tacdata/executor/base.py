"""The one interface ingest and phases map their per-episode task through."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from types import TracebackType
from typing import TypeVar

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
    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[R]:
        """``fn(item)`` for every item, yielded in the order of ``items``.

        Closing the iterator early cancels work not started yet.
        """

    def close(self) -> None:  # noqa: B027 (optional hook: most executors hold nothing)
        """Release workers or the cluster connection this executor started."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
