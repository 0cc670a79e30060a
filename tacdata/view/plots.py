"""Which plots a rig schema asks for: one per numeric feature, grippers in millimetres.

The same schema drives the raw view (source columns, scaled as ingest would store them) and
the dataset view (stored feature values), so both show the same entities:
``plots/gripper/width_mm`` (the measured width), ``plots/gripper/<feature>`` (other gripper
values), ``plots/joints/<feature>``, ``plots/eef/<feature>`` and ``plots/other/<feature>``.
"""

from __future__ import annotations

import re

from tacdata.schema import ColumnSpec, FeatureSpec, RigSchema
from tacdata.view.episode import PLOTS
from tacdata.view.series import PlotSpec

__all__ = ["GRIPPER_WIDTH", "dataset_plots", "raw_plots"]

GRIPPER_WIDTH = f"{PLOTS}/gripper/width_mm"
_MM_PER = {"m": 1000.0, "cm": 10.0, "mm": 1.0}
_JOINT = re.compile(r"^(j|joint_?)\d+$")


def raw_plots(schema: RigSchema) -> list[PlotSpec]:
    """Plots over the raw tables (sources are reader table names, values scaled as stored)."""
    g = schema.gripper_spec
    specs = []
    if g is not None:
        key = schema.streams[g.stream].key
        specs.append(PlotSpec(key, (g.column,), GRIPPER_WIDTH, g.scale_to_mm, ("width (mm)",)))
    for feature in schema.features.values():
        by_stream: dict[str, list[ColumnSpec]] = {}
        for c in feature.columns:
            by_stream.setdefault(c.stream, []).append(c)
        for stream, columns in by_stream.items():
            table = schema.streams[stream].key
            specs += _feature_plots(schema, feature.key, table, columns, raw=True)
    return specs


def dataset_plots(schema: RigSchema) -> list[PlotSpec]:
    """Plots over a dataset's numeric features (sources are feature keys, columns value names)."""
    specs = []
    width = _stored_width(schema)
    if width is not None:
        specs.append(PlotSpec(width[0], (width[1],), GRIPPER_WIDTH, width[2], ("width (mm)",)))
    for feature in schema.features.values():
        columns = list(_resolved(schema, feature).columns)
        measured = feature.shift is None
        specs += _feature_plots(schema, feature.key, feature.key, columns, raw=False, measured=measured)
    return specs


def _resolved(schema: RigSchema, feature: FeatureSpec) -> FeatureSpec:
    """A shift feature has the columns (names, units) of the feature it shifts."""
    while feature.shift is not None:
        feature = schema.features[feature.shift.of]
    return feature


def _stored_width(schema: RigSchema) -> tuple[str, str, float] | None:
    """``(feature, value name, factor to mm)`` of the stored measured width.

    The width is the value the schema's ``gripper`` declaration points at (its stream and
    column), whatever the feature calls it.
    """
    g = schema.gripper_spec
    if g is None:
        return None
    for feature in schema.features.values():
        if feature.shift is not None:
            continue  # a shifted copy (an action), not the measurement
        for c in feature.columns:
            if _is_width(schema, c):
                return feature.key, c.name, g.scale_to_mm / (c.scale or 1.0)
    return None


def _is_width(schema: RigSchema, c: ColumnSpec) -> bool:
    g = schema.gripper_spec
    return g is not None and c.stream == g.stream and c.column == g.column


def _feature_plots(
    schema: RigSchema, key: str, source: str, columns: list[ColumnSpec], *, raw: bool, measured: bool = True
) -> list[PlotSpec]:
    """The gripper value (in mm) and the other values of one feature, as plot specs.

    ``measured`` is false for a shifted copy of another feature (an action): its width
    column is a command, plotted beside the measured width rather than skipped.
    """
    out = []
    rest = []
    for c in columns:
        width = _is_width(schema, c)
        if width and measured:
            continue  # the measured width has its own plot
        if not (width or c.name == "gripper") or (c.unit or "") not in _MM_PER:
            rest.append(c)
        else:  # a gripper value of another feature (a command, a shifted action): in mm
            factor = _MM_PER[c.unit or "m"] * (c.scale if raw else 1.0)
            column = c.column if raw else c.name
            out.append(PlotSpec(source, (column,), f"{PLOTS}/gripper/{key}", factor, (f"{key} (mm)",)))
    if rest:
        out.append(
            PlotSpec(
                source,
                tuple(c.column if raw else c.name for c in rest),
                f"{PLOTS}/{_group(key, rest)}/{key}",
                tuple(c.scale for c in rest) if raw else 1.0,
                tuple(c.name + (f" ({c.unit})" if c.unit else "") for c in rest),
            )
        )
    return out


def _group(key: str, columns: list[ColumnSpec]) -> str:
    if all(_JOINT.match(c.name) or c.unit == "rad" for c in columns):
        return "joints"
    if "eef" in key or "pose" in key or "tcp" in key:
        return "eef"
    return "other"
