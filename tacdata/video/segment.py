"""Where one episode's frames sit inside a video file shared by several episodes (LeRobot v3.0).

A v3.0 dataset appends episodes to one MP4 per video feature; ``meta/episodes`` gives each
episode's file and its ``[from_timestamp, to_timestamp)`` span there. Stored timestamps are
nominal (``i / fps``) while the frames' pts are rounded to the stream's time base, so a frame
belongs to the episode when its pts falls in the span shifted back by half a frame. Every
reader of such a file (phases, the viewer, training, ``tacdata check``) applies this one rule.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path
from typing import Any

from tacdata.errors import DatasetError

__all__ = ["VideoSegment", "video_segment"]


@dataclass(frozen=True)
class VideoSegment:
    """One episode's span of a video feature's file.

    Attributes:
        key: The video feature (``observation.images.canvas``, ...).
        path: The video file.
        start_s: ``from_timestamp``: presentation time of the episode's first frame, in seconds.
        stop_s: ``to_timestamp``: end of the episode's span, in seconds (exclusive).
        fps: Dataset frame rate in Hz.
    """

    key: str
    path: Path
    start_s: float
    stop_s: float
    fps: float

    @property
    def half(self) -> float:
        """Half a frame period in seconds: the slack either side of the nominal timestamps."""
        return 0.5 / self.fps

    @property
    def window(self) -> tuple[float, float]:
        """``(lo, hi)``: frames with ``lo <= pts_s < hi`` belong to the episode."""
        half = self.half
        return self.start_s - half, self.stop_s - half

    @property
    def frames(self) -> int:
        """Frames the span holds at ``fps`` (``to_timestamp - from_timestamp`` is ``length / fps``)."""
        return round((self.stop_s - self.start_s) * self.fps)

    def contains(self, t: float) -> bool:
        """Whether a frame presented at ``t`` seconds (in the file) belongs to the episode."""
        lo, hi = self.window
        return lo <= t < hi


def video_segment(
    root: Path, info: Mapping[str, Any], row: Mapping[str, Any], key: str, *, fps: float | None = None
) -> VideoSegment:
    """The segment of video feature ``key`` for the episode of ``row`` (a ``meta/episodes`` row).

    Args:
        root: Dataset root.
        info: Parsed ``meta/info.json`` (``video_path`` and, unless ``fps`` is given, ``fps``).
        row: The episode's row of ``meta/episodes`` as plain values.
        key: Video feature.
        fps: Frame rate overriding ``info["fps"]`` (readers that default a missing rate).

    Raises:
        DatasetError: The row lacks the feature's file or timestamps (or holds nulls there), or
            ``info`` lacks ``video_path`` or ``fps``.
    """
    col = f"videos/{key}"
    index = row.get("episode_index")
    episode = f"episode_{int(index):06d}" if isinstance(index, Integral) else None
    rate = fps if fps is not None else info.get("fps")
    if not info.get("video_path") or not rate:
        raise DatasetError(
            "meta/info.json lacks video_path or fps; is this a LeRobot v3.0 dataset?",
            file=Path(root) / "meta" / "info.json",
        )
    try:
        rel = str(info["video_path"]).format(
            video_key=key,
            chunk_index=int(row[f"{col}/chunk_index"]),
            file_index=int(row[f"{col}/file_index"]),
        )
        start, stop = float(row[f"{col}/from_timestamp"]), float(row[f"{col}/to_timestamp"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(
            f"no video location for feature {key!r} in meta/episodes ({exc!r}); run `tacdata check`",
            episode=episode,
            stream=key,
            file=Path(root) / "meta" / "episodes",
        ) from exc
    return VideoSegment(key=key, path=Path(root) / rel, start_s=start, stop_s=stop, fps=float(rate))
