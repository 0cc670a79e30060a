"""Every threshold of the tactile data audit, each a named option with a documented default."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from tacdata.errors import TacdataError

__all__ = ["AuditOptions"]


@dataclass(frozen=True)
class AuditOptions:
    """Thresholds of ``tacdata audit``.

    Attributes:
        delay_threshold_frames: Flag an episode whose tactile delay departs from the session
            median of its view by more than this, and an episode whose views' delays differ
            from each other by more than this (frames).
        onset_before_frames: The onset of ``d_t`` at a hold start ``s`` is searched from
            ``s - onset_before_frames`` (contact often comes while the fingers still close;
            the default is the transition window's half width, 8).
        onset_after_frames: ... up to ``s + onset_after_frames`` (the largest delay measurable).
        sustain_frames: The step at a frame is the median of ``d_t`` over this many frames from
            it minus the median over as many before it (one noisy spike is no step).
        dead_level: A view is dead when no hold changes its image (middle of the hold against
            a frame before it, mean absolute difference) by this much (8-bit levels): it stays
            at its own noise floor through every hold.
        keyframe_guard_frames: Differences this many frames after a keyframe are left out of
            the onset search too (an encoder's quality refresh after a keyframe).
        frozen_s: Flag a view that repeats identical decoded frames for longer than this (s).
        drop_burst_frames: Flag a stream whose recorded timestamps skip this many frames or
            more in one gap (a dropped-frame burst).
        jitter_fraction: Flag a stream whose timestamp jitter (standard deviation of the
            period) exceeds this fraction of the period.
    """

    delay_threshold_frames: float = 3.0
    onset_before_frames: int = 8
    onset_after_frames: int = 30
    sustain_frames: int = 3
    dead_level: float = 1.0
    keyframe_guard_frames: int = 2
    frozen_s: float = 1.0
    drop_burst_frames: int = 3
    jitter_fraction: float = 0.25

    def __post_init__(self) -> None:
        problems = []
        if self.delay_threshold_frames < 0:
            problems.append(f"delay_threshold_frames must be >= 0, got {self.delay_threshold_frames}")
        if self.onset_before_frames < 0 or self.onset_after_frames < 1:
            problems.append("onset_before_frames must be >= 0 and onset_after_frames >= 1")
        if self.sustain_frames < 1:
            problems.append(f"sustain_frames must be >= 1, got {self.sustain_frames}")
        if self.frozen_s <= 0:
            problems.append(f"frozen_s must be > 0, got {self.frozen_s}")
        if self.drop_burst_frames < 1:
            problems.append(f"drop_burst_frames must be >= 1, got {self.drop_burst_frames}")
        if problems:
            raise TacdataError("invalid audit options: " + "; ".join(problems))

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready (recorded in ``audit.json`` and ``run.json``)."""
        return asdict(self)
