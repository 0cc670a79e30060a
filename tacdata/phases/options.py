"""Every threshold and choice of the Q2 protocol, with the defaults of docs/design.md."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from tacdata.errors import TacdataError

__all__ = ["ControlRate", "PhaseOptions"]


class ControlRate(enum.StrEnum):
    """Which control rate the finger speed ``v_t = |wf_t - wf_{t-1}| * fps`` uses.

    ``auto``: the schema's (the dataset's) rate, unless the gripper stream's recorded
    timestamps disagree with it by more than ``rate_tolerance``, then the measured one.
    ``measured``: always the measured rate (the schema's where the source has no timestamps).
    ``schema``: always the schema's rate (a disagreement is still warned about).
    """

    AUTO = "auto"
    MEASURED = "measured"
    SCHEMA = "schema"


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
        extra_lags: More lags analysed from the same decode (``--lag 1,5``: ``lag=1``,
            ``extra_lags=(5,)``); their contrasts go to ``by_lag``.
        length_tolerance_s: Warn (and count the episode in ``episodes_length_mismatch``)
            when the tactile views and the gripper stream differ in length by more than this
            (seconds); the analysis truncates to the shortest either way.
        control_rate: Where the control rate comes from (:class:`ControlRate`).
        rate_tolerance: Relative disagreement between measured and schema rate that warns.
    """

    lag: int = 1
    drop_keyframes: bool = True
    median_window: int = 5
    speed_mm_s: float = 10.0
    travel_mm: float = 3.0
    min_hold_frames: int = 15
    window_frames: int = 8
    extra_lags: tuple[int, ...] = ()
    length_tolerance_s: float = 1.0
    control_rate: ControlRate = ControlRate.AUTO
    rate_tolerance: float = 0.05

    def __post_init__(self) -> None:
        problems = []
        if self.lag < 1 or any(k < 1 for k in self.extra_lags):
            problems.append(f"lag must be at least 1 frame, got {', '.join(map(str, self.lags))}")
        if self.length_tolerance_s < 0:
            problems.append(f"length_tolerance_s must be >= 0, got {self.length_tolerance_s}")
        if not 0 <= self.rate_tolerance < 1:
            problems.append(f"rate_tolerance must be in [0, 1), got {self.rate_tolerance}")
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

    @property
    def lags(self) -> tuple[int, ...]:
        """Every lag of the run, the primary first, without repeats."""
        return tuple(dict.fromkeys((self.lag, *self.extra_lags)))

    def as_dict(self) -> dict[str, int | float | bool | str | list[int]]:
        """The options as a JSON-ready dict (recorded next to every result)."""
        return {
            "lag": self.lag,
            "lags": list(self.lags),
            "drop_keyframes": self.drop_keyframes,
            "median_window": self.median_window,
            "speed_mm_s": self.speed_mm_s,
            "travel_mm": self.travel_mm,
            "min_hold_frames": self.min_hold_frames,
            "window_frames": self.window_frames,
            "length_tolerance_s": self.length_tolerance_s,
            "control_rate": str(self.control_rate),
            "rate_tolerance": self.rate_tolerance,
        }
