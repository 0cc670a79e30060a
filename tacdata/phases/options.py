"""Every threshold and choice of the Q2 protocol, with the defaults of DESIGN.md."""

from __future__ import annotations

from dataclasses import dataclass

from tacdata.errors import TacdataError

__all__ = ["PhaseOptions"]


@dataclass(frozen=True)
class PhaseOptions:
    """Thresholds of the Q2 contact-transition diagnostic (defaults: the paper's protocol).

    Attributes:
        lag: Frame lag ``k`` of the activity ``c_t = mean_n mean|I_t - I_{t-k}|`` (paper: 1; 5 for
            the robustness check).
        drop_keyframes: Drop frame ``t`` when any tactile view has a keyframe in ``[t-k, t]``.
        median_window: Width in frames of the centred running median on the gripper width
            (odd; edges padded with the first/last value).
        speed_mm_s: A frame is a movement frame when the filtered finger speed exceeds this (mm/s).
        travel_mm: A movement closes (opens) when its net travel is below ``-travel_mm``
            (above ``+travel_mm``); anything in between is discarded (mm).
        min_hold_frames: Holds with ``e - s`` below this are discarded (frames).
        window_frames: Half width of a transition window: boundary ``b`` covers ``[b-w, b+w)``.
    """

    lag: int = 1
    drop_keyframes: bool = True
    median_window: int = 5
    speed_mm_s: float = 10.0
    travel_mm: float = 3.0
    min_hold_frames: int = 15
    window_frames: int = 8

    def __post_init__(self) -> None:
        problems = []
        if self.lag < 1:
            problems.append(f"lag must be at least 1 frame, got {self.lag}")
        if self.median_window < 1 or self.median_window % 2 == 0:
            problems.append(f"median_window must be an odd number of frames >= 1, got {self.median_window}")
        if self.speed_mm_s < 0:
            problems.append(f"speed_mm_s must be >= 0, got {self.speed_mm_s}")
        if self.travel_mm < 0:
            problems.append(f"travel_mm must be >= 0, got {self.travel_mm}")
        if self.min_hold_frames < 1:
            problems.append(f"min_hold_frames must be at least 1, got {self.min_hold_frames}")
        if self.window_frames < 0:
            problems.append(f"window_frames must be >= 0, got {self.window_frames}")
        if problems:
            raise TacdataError("invalid phase options: " + "; ".join(problems))

    def as_dict(self) -> dict[str, int | float | bool]:
        """The options as a JSON-ready dict (recorded next to every result)."""
        return {
            "lag": self.lag,
            "drop_keyframes": self.drop_keyframes,
            "median_window": self.median_window,
            "speed_mm_s": self.speed_mm_s,
            "travel_mm": self.travel_mm,
            "min_hold_frames": self.min_hold_frames,
            "window_frames": self.window_frames,
        }
