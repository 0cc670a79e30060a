"""Options of an ingest run: video settings per feature kind, view features, run control."""

from __future__ import annotations

from dataclasses import dataclass, field

from tacdata.dataset.features import TactileMode, VideoFeature, VideoKind
from tacdata.video.encode import VideoSettings

__all__ = ["IngestOptions", "TactileMode", "VideoFeature", "VideoKind"]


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
