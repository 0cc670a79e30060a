"""The small interface every raw-recording reader implements.

A *source* (folder tree, MCAP file, ROS bag) yields *episodes*; an episode is a set of named
streams with timestamps. Readers are picked from a registry (:mod:`tacdata.sources.registry`)
by what the path looks like, never by an if/elif chain in callers.

Time is integer nanoseconds everywhere inside tacdata (``*_ns`` names).
"""

from __future__ import annotations

import enum
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from tacdata.video.scale import ScaleTo

__all__ = [
    "EpisodeReader",
    "Frame",
    "StreamInfo",
    "StreamKind",
    "Table",
]


class StreamKind(enum.Enum):
    """What a stream carries."""

    CAMERA = "camera"
    TACTILE = "tactile"
    TABLE = "table"


@dataclass(frozen=True)
class StreamInfo:
    """Description of one stream of an episode.

    Attributes:
        name: Stream name (folder name, CSV folder name, or topic).
        kind: Camera/tactile video, or a numeric table.
        path: File that holds the stream (for provenance and error messages).
        frames: Number of frames or rows, when known without decoding.
        codec: Video codec name (``h264``, ``hevc``, ...) for video streams.
        width: Frame width in pixels for video streams.
        height: Frame height in pixels for video streams.
    """

    name: str
    kind: StreamKind
    path: Path
    frames: int | None = None
    codec: str | None = None
    width: int | None = None
    height: int | None = None


@dataclass(frozen=True)
class Frame:
    """One decoded video frame.

    Attributes:
        index: Position of the frame in decode (presentation) order, from 0.
        time_ns: Capture time in nanoseconds (from timestamps.csv or message stamps),
            ``None`` when the source has no timestamps.
        image: ``(H, W, 3)`` uint8 RGB image.
        keyframe: Whether the codec marked this frame as a keyframe.
    """

    index: int
    time_ns: int | None
    image: np.ndarray
    keyframe: bool


@dataclass(frozen=True)
class Table:
    """A numeric stream: named float64 columns with optional per-row times.

    Attributes:
        name: Stream name.
        path: File the table came from.
        columns: Column name to ``(N,)`` float64 array, in file order.
        time_ns: ``(N,)`` int64 row times in nanoseconds, or ``None``.
    """

    name: str
    path: Path
    columns: dict[str, np.ndarray]
    time_ns: np.ndarray | None = None
    units: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        """Stack the named columns into an ``(N, len(names))`` float64 array."""
        return np.stack([self.columns[n] for n in names], axis=1)


@runtime_checkable
class EpisodeReader(Protocol):
    """One raw episode, readable stream by stream without loading whole videos."""

    @property
    def episode_id(self) -> str:
        """Stable identifier, e.g. ``2025-01-01/alice/episode_0003``."""
        ...

    @property
    def root(self) -> Path:
        """Folder or file the episode lives in."""
        ...

    def streams(self) -> list[StreamInfo]:
        """All streams present in the episode."""
        ...

    def metadata(self) -> dict[str, Any]:
        """Episode metadata (``metadata.json`` for folders; may be empty)."""
        ...

    def read_table(self, name: str) -> Table:
        """Read a numeric stream whole (tables are small)."""
        ...

    def frame_times_ns(self, name: str) -> np.ndarray | None:
        """Per-frame capture times of a video stream, without decoding it."""
        ...

    def iter_frames(self, name: str, *, threads: bool = True, size: ScaleTo | None = None) -> Iterator[Frame]:
        """Decode a video stream frame by frame (RGB).

        Args:
            name: The stream.
            threads: Let the decoder use several threads (``False``: one core per stream,
                when episodes already run in parallel).
            size: ``(width, height)`` to scale every frame to while decoding it (area
                averaging when shrinking), or a function of the stored size giving it;
                ``None``: the stored resolution.
        """
        ...

    def source_files(self) -> list[Path]:
        """Every file the episode was read from (for provenance hashes)."""
        ...
