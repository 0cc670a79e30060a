"""The rig schema as frozen dataclasses: streams, numeric features, views and the canvas.

A :class:`RigSchema` is built from a validated YAML document (:mod:`tacdata.schema.load`)
and converted to LeRobot's dict form only at the dataset boundary.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from tacdata.canvas import CanvasLayout, Fit, TileKind
from tacdata.errors import SchemaError
from tacdata.sources.base import StreamKind

__all__ = [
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
]


class SourceLayout(enum.StrEnum):
    """How a rig's raw recordings are stored."""

    FOLDER = "folder"
    MCAP = "mcap"
    ROSBAG = "rosbag"


class TimeSource(enum.StrEnum):
    """Which clock a message-based stream's timestamps come from."""

    HEADER = "header"  # the message's own header stamp (capture time)
    LOG = "log"  # the time the recorder logged it (folder CSVs: their time column)
    PUBLISH = "publish"  # the publisher's send time


@dataclass(frozen=True)
class SourceSpec:
    """Layout of the raw recordings and options for its reader."""

    layout: SourceLayout = SourceLayout.FOLDER
    episode_marker: str | None = None
    options: dict[str, str | int | float] = field(default_factory=dict)


@dataclass(frozen=True)
class StreamSpec:
    """One raw stream: ``name`` in the schema, ``key`` in the reader (folder name or topic)."""

    name: str
    kind: StreamKind
    key: str
    msg_field: str | None = None
    #: ``None``: the reader's default (header stamp when the message has one, else log time).
    time_source: TimeSource | None = None
    optional: bool = False
    units: dict[str, str] = field(default_factory=dict)
    #: 16-bit depth: the raw value stored as white (``None``: 8-bit images only).
    depth_max: int | None = None


@dataclass(frozen=True)
class ColumnSpec:
    """One value of a numeric feature: ``stored = source[column] * scale + offset``."""

    stream: str
    column: str
    name: str
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class ShiftSpec:
    """A feature derived from another: ``value[t] = of[t + steps]``, tail padded with the last."""

    of: str
    steps: int = 1


@dataclass(frozen=True)
class FeatureSpec:
    """A LeRobot numeric feature: either columns of tables, or a shift of another feature."""

    key: str
    columns: tuple[ColumnSpec, ...] = ()
    shift: ShiftSpec | None = None
    dtype: str = "float32"

    @property
    def names(self) -> list[str]:
        """Names of the feature's values (LeRobot ``names``)."""
        return [c.name for c in self.columns]


@dataclass(frozen=True)
class GripperSpec:
    """Where the measured gripper width lives and how to turn it into metres."""

    stream: str
    key: str
    column: str
    unit: str
    scale_to_m: float

    @property
    def scale_to_mm(self) -> float:
        """Millimetres per source unit."""
        return self.scale_to_m * 1000.0


@dataclass(frozen=True)
class ViewSpec:
    """A camera view: its schema stream, reader key, kind and fit."""

    name: str
    stream: str
    key: str
    kind: TileKind
    fit: Fit

    @property
    def feature_key(self) -> str:
        """Key of the view's own video feature, ``observation.images.<name>``."""
        return f"observation.images.{self.name}"


@dataclass(frozen=True)
class CanvasSpec:
    """Which views go on the canvas and the tile sizes; no views: the dataset has no canvas."""

    feature: str = "observation.images.canvas"
    view_size: int = 256
    tactile_size: int = 128
    visual: tuple[str, ...] = ()
    tactile: tuple[str, ...] = ()


@dataclass(frozen=True)
class TaskSpec:
    """Task text source: a metadata key (with optional default) or a fixed string."""

    metadata_key: str | None = None
    fixed: str | None = None
    default: str | None = None


@dataclass(frozen=True)
class ClockSpec:
    """The control clock: rows of a table or frames of a camera stream, or a fixed-rate grid."""

    stream: str | None = None
    rate: float | None = None


@dataclass(frozen=True)
class AlignmentSpec:
    """Alignment policy: tolerance in seconds (``None``: half a period), hold limit in ticks."""

    tolerance_s: float | None = None
    max_hold: int = 3
    index_fallback: bool = True
    #: ``auto``, ``index`` or ``timestamps``: how tables meet a table clock (:meth:`tables_by_time`).
    tables: str = "auto"

    def tables_by_time(self, layout: SourceLayout) -> bool:
        """Whether tables meet a table clock by timestamps (``auto``: MCAP and bags, whose topics
        run at their own rates) rather than one row per tick (``auto``: folder rigs)."""
        if self.tables == "auto":
            return layout is not SourceLayout.FOLDER
        return self.tables == "timestamps"


@dataclass(frozen=True)
class RigSchema:
    """A validated rig description. Build with :func:`tacdata.schema.load_schema`."""

    name: str
    robot_type: str
    fps: int
    streams: dict[str, StreamSpec]
    features: dict[str, FeatureSpec]
    views: dict[str, ViewSpec]
    canvas: CanvasSpec
    source: SourceSpec = field(default_factory=SourceSpec)
    task: TaskSpec = field(default_factory=TaskSpec)
    clock: ClockSpec = field(default_factory=ClockSpec)
    alignment: AlignmentSpec = field(default_factory=AlignmentSpec)
    gripper_spec: GripperSpec | None = None
    description: str = ""
    document: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    path: Path | None = field(default=None, compare=False)

    # -- accessors other areas use ---------------------------------------------------------

    @property
    def control_fps(self) -> int:
        """Control rate in Hz (the dataset fps)."""
        return self.fps

    @property
    def period_ns(self) -> int:
        """Control period in nanoseconds."""
        return round(1e9 / self.fps)

    @property
    def gripper(self) -> GripperSpec:
        """The measured gripper width stream (stream name, reader key, column, scale to metres)."""
        if self.gripper_spec is None:
            raise SchemaError(f"schema {self.name!r} has no `gripper` section", file=self.path)
        return self.gripper_spec

    def stream(self, name: str) -> StreamSpec:
        """A stream by schema name."""
        try:
            return self.streams[name]
        except KeyError:
            raise SchemaError(
                f"no stream {name!r} in schema {self.name!r}; streams: {', '.join(self.streams)}",
                file=self.path,
            ) from None

    def views_of(self, kind: TileKind) -> list[ViewSpec]:
        """Views of one kind, canvas views first in canvas order, then the others."""
        order = self.canvas.visual if kind is TileKind.VISUAL else self.canvas.tactile
        on = [self.views[n] for n in order]
        return on + [v for v in self.views.values() if v.kind is kind and v.name not in order]

    @property
    def visual_views(self) -> list[ViewSpec]:
        """Visual views (canvas order first)."""
        return self.views_of(TileKind.VISUAL)

    @property
    def tactile_views(self) -> list[ViewSpec]:
        """Tactile views (canvas order first, left sensor first)."""
        return self.views_of(TileKind.TACTILE)

    @property
    def visual_streams(self) -> list[str]:
        """Reader keys of the visual canvas views, left to right."""
        return [self.views[n].key for n in self.canvas.visual]

    @property
    def tactile_streams(self) -> list[str]:
        """Reader keys of the tactile canvas views, top to bottom."""
        return [self.views[n].key for n in self.canvas.tactile]

    @property
    def has_canvas(self) -> bool:
        """Whether the dataset gets a visuo-tactile canvas feature (the schema has a ``canvas``)."""
        return bool(self.canvas.visual or self.canvas.tactile)

    @property
    def canvas_feature(self) -> str:
        """The canvas video feature key."""
        return self.canvas.feature

    @property
    def clock_kind(self) -> StreamKind | None:
        """Kind of the clock stream (table or camera/tactile), ``None`` for a fixed-rate clock."""
        return self.streams[self.clock.stream].kind if self.clock.stream is not None else None

    @cached_property
    def canvas_layout(self) -> CanvasLayout:
        """The canvas layout; tile names are view names, tile sources their schema streams.

        Raises:
            SchemaError: The schema has no canvas (check :attr:`has_canvas` first).
        """
        if not self.has_canvas:
            raise SchemaError(
                f"schema {self.name!r} has no canvas (its views are stored as their own features)",
                file=self.path,
            )
        views = [self.views[n] for n in (*self.canvas.visual, *self.canvas.tactile)]
        layout = CanvasLayout.tiled(
            [v.stream for v in views if v.kind is TileKind.VISUAL],
            [v.stream for v in views if v.kind is TileKind.TACTILE],
            view_size=self.canvas.view_size,
            tactile_size=self.canvas.tactile_size,
            names={v.stream: v.name for v in views},
        )
        fits = {v.stream: v.fit for v in views}
        if any(t.fit is not fits[t.source] for t in layout.tiles):
            from dataclasses import replace

            layout = CanvasLayout(
                height=layout.height,
                width=layout.width,
                tiles=tuple(replace(t, fit=fits[t.source]) for t in layout.tiles),
            )
        return layout

    def layout(self) -> CanvasLayout:
        """The canvas layout (same as :attr:`canvas_layout`)."""
        return self.canvas_layout

    @property
    def numeric_features(self) -> list[FeatureSpec]:
        """Numeric features in schema order."""
        return list(self.features.values())

    def to_dict(self) -> dict[str, Any]:
        """The validated document (defaults filled in), JSON-ready; :func:`from_dict` reverses it."""
        return dict(self.document)
