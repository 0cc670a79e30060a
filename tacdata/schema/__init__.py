"""Rig schemas: declarative YAML descriptions of a rig's streams, features, views and canvas."""

from tacdata.schema.load import DEFAULT_SCHEMA, default_schema, load_schema, schema_from_dict
from tacdata.schema.model import (
    AlignmentSpec,
    CanvasSpec,
    ClockSpec,
    ColumnSpec,
    FeatureSpec,
    GripperSpec,
    RigSchema,
    ShiftSpec,
    SourceLayout,
    SourceSpec,
    StreamSpec,
    TaskSpec,
    TimeSource,
    ViewSpec,
)
from tacdata.schema.spec import json_schema

__all__ = [
    "DEFAULT_SCHEMA",
    "AlignmentSpec",
    "CanvasSpec",
    "ClockSpec",
    "ColumnSpec",
    "FeatureSpec",
    "GripperSpec",
    "RigSchema",
    "ShiftSpec",
    "SourceLayout",
    "SourceSpec",
    "StreamSpec",
    "TaskSpec",
    "TimeSource",
    "ViewSpec",
    "default_schema",
    "json_schema",
    "load_schema",
    "schema_from_dict",
]
