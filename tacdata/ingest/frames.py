"""Step decoded camera frames along the control clock, decoding in background threads.

A :class:`FrameCursor` wraps one stream's frame iterator and returns the frame a tick
needs (``source_index[t]``), skipping dropped frames and repeating held ones. Decoding runs
in a thread with a small bounded queue, so at most a handful of frames per stream are ever
in memory and PyAV decodes while the main thread tiles and encodes.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from types import TracebackType

from tacdata.errors import DecodeError, TacdataError
from tacdata.sources.base import Frame

__all__ = ["FrameCursor", "prefetch"]

_DONE = object()


class _Prefetch:
    """Run an iterator in a daemon thread, handing items over through a bounded queue."""

    def __init__(self, source: Iterator[Frame], depth: int) -> None:
        self._queue: queue.Queue[object] = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._source = source
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            for item in self._source:
                while not self._stop.is_set():
                    try:
                        self._queue.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    return
            self._put(_DONE)
        except BaseException as exc:  # handed to the consumer, which re-raises it
            self._put(exc)

    def _put(self, item: object) -> None:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def __iter__(self) -> Iterator[Frame]:
        while True:
            item = self._queue.get()
            if item is _DONE:
                return
            if isinstance(item, BaseException):
                raise item
            yield item  # type: ignore[misc]

    def close(self) -> None:
        self._stop.set()
        close = getattr(self._source, "close", None)
        self._thread.join(timeout=5)
        if close is not None and not self._thread.is_alive():
            close()


def prefetch(source: Iterator[Frame], *, depth: int = 4) -> _Prefetch:
    """Decode ``source`` ahead in a background thread, at most ``depth`` frames buffered."""
    return _Prefetch(source, depth)


class FrameCursor:
    """Return the frame with a given source index, advancing monotonically.

    Args:
        frames: The stream's frames in presentation order.
        stream: Stream name (for errors).
        episode: Episode id (for errors).
        expected: Frames the stream should have (for the truncation message).
        threaded: Decode in a background thread.
    """

    def __init__(
        self,
        frames: Iterator[Frame],
        *,
        stream: str,
        episode: str,
        expected: int | None,
        threaded: bool = True,
    ) -> None:
        self._pre = prefetch(frames) if threaded else None
        self._it = iter(self._pre) if self._pre is not None else frames
        self._current: Frame | None = None
        self._pos = -1
        self.stream = stream
        self.episode = episode
        self.expected = expected

    @property
    def decoded(self) -> int:
        """Frames decoded so far."""
        return self._pos + 1

    def get(self, index: int) -> Frame:
        """The frame at ``index`` (>= the last index asked for)."""
        while self._pos < index:
            try:
                self._current = next(self._it)
            except StopIteration:
                expected = f", but {self.expected} were expected" if self.expected is not None else ""
                raise DecodeError(
                    f"video ended after {self._pos + 1} frames{expected}; the file is truncated",
                    episode=self.episode,
                    stream=self.stream,
                ) from None
            except TacdataError as exc:
                raise exc.with_context(episode=self.episode) from exc.__cause__
            self._pos += 1
        if self._current is None:
            raise DecodeError("no frame decoded", episode=self.episode, stream=self.stream)
        return self._current

    def drain(self) -> int:
        """Decode the rest of the stream and return the total frame count."""
        for _ in self._it:
            self._pos += 1
        return self._pos + 1

    def close(self) -> None:
        if self._pre is not None:
            self._pre.close()

    def __enter__(self) -> FrameCursor:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
