"""Options of an ingest run: video settings per feature kind, view features, run control."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

from tacdata.video.encode import VideoSettings

__all__ = ["IngestOptions", "TactileMode", "VideoFeature", "VideoKind"]


class VideoKind(enum.StrEnum):
    """What a video feature shows."""

    CANVAS = "canvas"
    VISUAL = "visual"
    TACTILE = "tactile"


class TactileMode(enum.StrEnum):
    """How tactile view features are stored."""

    ENCODE = "encode"  # decode and re-encode with the tactile settings
    COPY = "copy"  # remux the source bitstream where frames map 1:1 onto the clock


@dataclass(frozen=True)
class VideoFeature:
    """One video feature of the dataset: key, kind, source view (or canvas) and settings."""

    key: str
    kind: VideoKind
    source: str
    settings: VideoSettings
    mode: TactileMode = TactileMode.ENCODE

    def describe(self) -> dict[str, Any]:
        """The ``video_features`` entry of ``meta/tacdata.json``.

        In copy mode the stored stream is the source bitstream (its own codec and keyframes);
        ``codec``, ``gop`` and ``crf`` then describe the re-encode used for episodes whose
        frames do not map 1:1, and ``stored`` says so.
        """
        entry: dict[str, Any] = {
            "kind": self.kind.value,
            "source": self.source,
            "codec": self.settings.codec,
            "gop": self.settings.gop,
            "crf": self.settings.crf,
            "pix_fmt": self.settings.pix_fmt,
            "mode": self.mode.value,
        }
        if self.mode is TactileMode.COPY:
            entry["stored"] = "source bitstream; codec/gop/crf only where an episode is re-encoded"
        return entry


@dataclass(frozen=True)
class IngestOptions:
    """Everything about an ingest run except sources, schema and output.

    Attributes:
        repo_id: LeRobot ``repo_id`` written into the dataset.
        canvas_video: Codec settings of the canvas feature (LeRobot's defaults).
        view_features: Also store every view as its own ``observation.images.<view>`` feature.
        visual_video: Codec settings of visual view features.
        tactile_video: Codec settings of tactile view features (re-encode mode, or fallback).
        tactile_mode: ``encode`` or ``copy`` (remux the source bitstream where frames map 1:1).
        workers: Episodes staged in parallel (``None``: one per core).
        keep_going: Report bad episodes and ingest the rest instead of stopping.
        overwrite: Replace an existing output dataset instead of appending to it.
        tolerance_s: Override of the schema's alignment tolerance in seconds.
        max_hold: Override of the schema's hold limit in ticks.
        decode_threads: Decode source streams in background threads.
        decoder_scaling: Scale each canvas view to its tile inside FFmpeg's conversion to RGB
            (one pass in the decode thread; about 1.5x faster ingest) instead of converting
            at full size and resizing with OpenCV's area filter. The two differ by about one
            8-bit level once the canvas is stored in 4:2:0, because FFmpeg's scaler keeps
            chroma at 4:2:0 resolution; with a 4:4:4 canvas (``canvas_video.pix_fmt``)
            tacdata always resizes with OpenCV.
        commit_every_s: Make appended episodes visible at least this often (seconds).
    """

    repo_id: str = "tacdata/dataset"
    canvas_video: VideoSettings = field(default_factory=VideoSettings)
    view_features: bool = False
    visual_video: VideoSettings = field(default_factory=VideoSettings)
    tactile_video: VideoSettings = field(default_factory=VideoSettings)
    tactile_mode: TactileMode = TactileMode.ENCODE
    workers: int | None = None
    keep_going: bool = False
    overwrite: bool = False
    tolerance_s: float | None = None
    max_hold: int | None = None
    decode_threads: bool = True
    decoder_scaling: bool = True
    commit_every_s: float = 60.0

    def settings_for(self, kind: VideoKind) -> VideoSettings:
        """Codec settings of a feature kind."""
        if kind is VideoKind.CANVAS:
            return self.canvas_video
        return self.tactile_video if kind is VideoKind.TACTILE else self.visual_video
