"""Task presets of the synthetic rig, mirroring the five tasks of the TacPAC paper."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PRESETS", "TaskPreset", "get_preset"]


@dataclass(frozen=True)
class TaskPreset:
    """How a teleoperator performs one task, as distributions of durations and widths.

    Durations are in seconds, widths in millimetres. Each ``(lo, hi)`` pair is sampled
    uniformly per episode (or per object).

    Attributes:
        name: Short task name (``plug``, ``fruit``, ...).
        instruction: The language instruction written to ``metadata.json``.
        objects: Number of objects grasped one after the other.
        object_width_mm: Width of the grasped object (where the fingers stop).
        approach_s: Free-space approach before the first closure.
        hold_s: How long each object is held (carried, inserted, twisted).
        between_s: Travel between objects with the gripper partly open.
        post_s: Retreat after the last release.
        reopen_mm: How far the gripper reopens between objects (partial reopening).
        imprint: Shape pressed into the gel (``rect``, ``ellipse``, ``ridge``, ``band``, ``edge``).
        shear_px: Peak shear displacement of the gel markers while holding, in pixels at 480x640.
    """

    name: str
    instruction: str
    objects: int
    object_width_mm: tuple[float, float]
    approach_s: tuple[float, float]
    hold_s: tuple[float, float]
    between_s: tuple[float, float]
    post_s: tuple[float, float]
    reopen_mm: tuple[float, float]
    imprint: str
    shear_px: float


PRESETS: dict[str, TaskPreset] = {
    p.name: p
    for p in (
        TaskPreset(
            name="plug",
            instruction="Pick up the plug and insert it into the power strip.",
            objects=1,
            object_width_mm=(14.0, 18.0),
            approach_s=(2.5, 4.0),
            hold_s=(4.0, 6.5),
            between_s=(0.0, 0.0),
            post_s=(1.5, 2.5),
            reopen_mm=(0.0, 0.0),
            imprint="rect",
            shear_px=9.0,
        ),
        TaskPreset(
            name="fruit",
            instruction="Put the three fruits into the basket one by one.",
            objects=3,
            object_width_mm=(42.0, 60.0),
            approach_s=(2.0, 3.0),
            hold_s=(1.5, 2.5),
            between_s=(1.5, 2.5),
            post_s=(1.0, 2.0),
            reopen_mm=(12.0, 20.0),
            imprint="ellipse",
            shear_px=4.0,
        ),
        TaskPreset(
            name="chip",
            instruction="Pick up the potato chip without breaking it and place it on the plate.",
            objects=1,
            object_width_mm=(3.0, 5.0),
            approach_s=(2.5, 4.0),
            hold_s=(2.5, 4.0),
            between_s=(0.0, 0.0),
            post_s=(1.5, 2.5),
            reopen_mm=(0.0, 0.0),
            imprint="ridge",
            shear_px=3.0,
        ),
        TaskPreset(
            name="bottle",
            instruction="Pick up the bottle and place it upright on the shelf.",
            objects=1,
            object_width_mm=(55.0, 65.0),
            approach_s=(2.0, 3.5),
            hold_s=(3.5, 5.5),
            between_s=(0.0, 0.0),
            post_s=(1.5, 2.5),
            reopen_mm=(0.0, 0.0),
            imprint="band",
            shear_px=11.0,
        ),
        TaskPreset(
            name="card",
            instruction="Pick up the card and insert it into the card reader slot.",
            objects=1,
            object_width_mm=(1.0, 2.0),
            approach_s=(2.5, 4.0),
            hold_s=(4.0, 6.0),
            between_s=(0.0, 0.0),
            post_s=(1.5, 2.5),
            reopen_mm=(0.0, 0.0),
            imprint="edge",
            shear_px=8.0,
        ),
    )
}


def get_preset(name: str) -> TaskPreset:
    """Look a preset up by name, with a helpful error listing the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        from tacdata.errors import TacdataError

        known = ", ".join(sorted(PRESETS))
        raise TacdataError(f"unknown task preset {name!r}; choose one of: {known}") from None
