"""The rig schema's shape, declared once: validation and the JSON Schema export both use it.

A :class:`Field` describes one YAML key (type, default, allowed values, documentation);
a *section* is a mapping of key to field. :func:`check` walks a parsed YAML document
against a section and fills defaults, naming the exact key path of anything wrong;
:func:`json_schema` turns the same declaration into a JSON Schema for editors.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tacdata.errors import SchemaError

__all__ = ["NAME_CHARS", "RIG", "Field", "check", "json_schema"]


@dataclass(frozen=True)
class Field:
    """One key of a schema section.

    Attributes:
        type: ``str``, ``int``, ``float``, ``bool``, ``enum``, ``obj`` (a sub-section),
            ``map`` (user-named keys, each a ``item``), ``list`` (of ``item``), ``scalars``
            (a mapping of names to strings or numbers).
        required: The key must be present.
        default: Value filled in when the key is absent.
        choices: Allowed values of an ``enum``.
        sub: The sub-section of an ``obj``.
        item: Element field of a ``map`` or ``list``.
        shorthand: For an ``obj`` element: a bare string stands for ``{shorthand: string}``.
        minimum: Smallest allowed number.
        maximum: Largest allowed number (every number must also be finite).
        nullable: ``null`` is allowed (and is the default when not required).
        empty: A ``map`` may be empty (``{}``), a ``str`` may be ``""``.
        names: The keys of a ``map`` (or a ``str`` value) become LeRobot feature keys or
            file names, so they are limited to :data:`NAME_CHARS`.
        doc: What the key means (goes into the JSON Schema description).
    """

    type: str
    required: bool = False
    default: Any = None
    choices: tuple[str, ...] = ()
    sub: Mapping[str, Field] | None = None
    item: Field | None = None
    shorthand: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    nullable: bool = False
    empty: bool = False
    names: bool = False
    doc: str = ""


#: Characters allowed in stream, feature and view names: LeRobot turns feature keys into
#: folder names (``videos/<key>/``) and parquet columns, so no ``/``, spaces or quotes.
NAME_CHARS = "letters, digits, '_', '-' and '.'"
_NAME = re.compile(r"[A-Za-z0-9_.\-]+")
#: Bound of scales and offsets: far beyond any unit conversion, far below float overflow.
_BIG = 1e12


def _section(**fields: Field) -> dict[str, Field]:
    return dict(fields)


def _optional_named_map(entry: dict[str, Field], doc: str) -> Field:
    """A map of named entries (LeRobot-safe names) that may be absent or empty."""
    return Field("map", default={}, empty=True, names=True, item=Field("obj", sub=entry), doc=doc)


_COLUMN = _section(
    column=Field("str", required=True, doc="Column name in the source table."),
    stream=Field("str", doc="Stream of the column (defaults to the feature's stream)."),
    name=Field("str", doc="Name of the value in the feature (defaults to the column name)."),
    unit=Field("str", doc="Unit after scaling (m, rad, normalized, ...)."),
    scale=Field(
        "float", default=1.0, minimum=-_BIG, maximum=_BIG, doc="Stored value = source value * scale + offset."
    ),
    offset=Field("float", default=0.0, minimum=-_BIG, maximum=_BIG, doc="Added after scaling."),
)

_FEATURE = _section(
    stream=Field("str", doc="Default stream of the columns."),
    columns=Field(
        "list",
        item=Field("obj", sub=_COLUMN, shorthand="column"),
        doc="Columns of the feature, in order; a bare string is a column of `stream`.",
    ),
    shift=Field(
        "obj",
        sub=_section(
            of=Field("str", required=True, doc="Feature whose values are shifted."),
            steps=Field(
                "int", default=1, minimum=0, maximum=1_000_000, doc="value[t] = of[t + steps]; tail padded."
            ),
        ),
        doc="Derive the feature from another by a time shift (upstream's action = next state).",
    ),
    dtype=Field("enum", default="float32", choices=("float32", "float64"), doc="Stored dtype."),
)

_STREAM = _section(
    kind=Field("enum", required=True, choices=("camera", "tactile", "table"), doc="What it carries."),
    key=Field("str", required=True, doc="Folder name (folder layout) or topic (MCAP, bags)."),
    field=Field("str", doc="Message field to read (MCAP/bags), e.g. `position` of a JointState."),
    time_source=Field(
        "enum",
        nullable=True,
        choices=("header", "log", "publish"),
        doc=(
            "Timestamps: message header stamp, log (record) time, or publish time. Default: the "
            "header stamp when the message has one, else the log time."
        ),
    ),
    optional=Field("bool", default=False, doc="Episodes may lack this stream."),
    depth_max=Field(
        "int",
        minimum=1,
        maximum=65535,
        doc=(
            "16-bit depth images (mono16, 16UC1): the raw value stored as white in the 8-bit "
            "video (e.g. 4000 = 4 m of depth in millimetres); required for such streams."
        ),
    ),
    units=Field("scalars", default={}, doc="Unit of each column of a table, by column name."),
)

_VIEW = _section(
    stream=Field("str", required=True, doc="Camera or tactile stream shown in this view."),
    kind=Field("enum", required=True, choices=("visual", "tactile"), doc="Visual or tactile view."),
    fit=Field("enum", choices=("crop", "stretch"), doc="Default: crop for visual, stretch for tactile."),
)

RIG: dict[str, Field] = _section(
    name=Field("str", required=True, doc="Schema name."),
    description=Field("str", empty=True, doc='Free text (optional; datasets of tacdata 0.1 store "").'),
    robot_type=Field("str", required=True, doc="LeRobot `robot_type`."),
    fps=Field("int", required=True, minimum=1, maximum=100_000, doc="Control rate in Hz (the dataset fps)."),
    source=Field(
        "obj",
        default={},
        sub=_section(
            layout=Field("enum", default="folder", choices=("folder", "mcap", "rosbag"), doc="Layout."),
            episode_marker=Field("str", doc="MCAP/bags: topic whose messages mark episode boundaries."),
            options=Field("scalars", default={}, doc="Reader options passed verbatim."),
        ),
        doc="How raw recordings are laid out.",
    ),
    task=Field(
        "obj",
        default={},
        sub=_section(
            metadata_key=Field("str", doc="Metadata key holding the task text."),
            fixed=Field("str", doc="A fixed task text for every episode."),
            default=Field("str", doc="Task text when the metadata key is absent."),
        ),
        doc="Where each episode's task (language instruction) comes from.",
    ),
    clock=Field(
        "obj",
        default={},
        sub=_section(
            stream=Field(
                "str", doc="Stream whose rows (a table) or frames (a camera) are the control ticks."
            ),
            rate=Field(
                "float",
                minimum=0.001,
                maximum=100_000,
                doc="Fixed-rate grid in Hz over the time range every stream covers, instead of a stream.",
            ),
        ),
        doc="The control clock every stream is aligned to.",
    ),
    alignment=Field(
        "obj",
        default={},
        sub=_section(
            tolerance_s=Field(
                "float", minimum=0.0, maximum=3600.0, doc="Max frame-to-tick offset; null: half a period."
            ),
            max_hold=Field(
                "int", default=3, minimum=0, maximum=1_000_000, doc="Ticks a gap may be filled by holding."
            ),
            index_fallback=Field("bool", default=True, doc="Align streams without timestamps by index."),
            tables=Field(
                "enum",
                default="auto",
                choices=("auto", "index", "timestamps"),
                doc="How tables meet a table clock: `index` (one row per tick, as a folder rig records), "
                "`timestamps` (each row to its nearest tick within tolerance, gaps held like frames: "
                "topics at their own rates); `auto`: index for folder layouts, timestamps for MCAP/bags.",
            ),
        ),
        doc="Alignment policy of camera frames and table rows onto control ticks.",
    ),
    streams=Field("map", required=True, names=True, item=Field("obj", sub=_STREAM), doc="Streams by name."),
    features=_optional_named_map(_FEATURE, "LeRobot numeric features (none: a dataset of videos only)."),
    gripper=Field(
        "obj",
        sub=_section(
            stream=Field("str", required=True, doc="Stream of the measured gripper width."),
            column=Field("str", required=True, doc="Column of the width."),
            unit=Field("enum", default="m", choices=("m", "mm", "cm", "normalized"), doc="Unit."),
            scale=Field(
                "float", minimum=1e-9, maximum=1e3, doc="Metres per source unit (required for `normalized`)."
            ),
        ),
        doc="Measured gripper width (phase segmentation).",
    ),
    views=_optional_named_map(_VIEW, "Camera views by name (none: a numeric-only dataset)."),
    canvas=Field(
        "obj",
        sub=_section(
            feature=Field(
                "str", default="observation.images.canvas", names=True, doc="Canvas video feature key."
            ),
            view_size=Field(
                "int", default=256, minimum=16, maximum=4096, doc="Side of each visual tile (px)."
            ),
            tactile_size=Field(
                "int", default=128, minimum=8, maximum=4096, doc="Side of each tactile tile (px)."
            ),
            visual=Field("list", default=[], item=Field("str"), doc="Visual views, left to right."),
            tactile=Field("list", default=[], item=Field("str"), doc="Tactile views, top to bottom."),
        ),
        doc="The shared visuo-tactile canvas (absent: no canvas, every view is its own feature).",
    ),
)


def check(data: Any, section: Mapping[str, Field] = RIG, *, path: str = "", file: Path | None = None) -> Any:
    """Validate ``data`` against ``section`` and return it with defaults filled in.

    Raises:
        SchemaError: Naming the key path, what was expected and what was found.
    """
    return _check_obj(data, section, path, file)


def _fail(path: str, expected: str, found: Any, file: Path | None) -> SchemaError:
    where = path or "<top level>"
    return SchemaError(f"{where}: expected {expected}, found {_show(found)}", file=file)


def _show(value: Any) -> str:
    if isinstance(value, Mapping):
        return f"a mapping with keys {sorted(map(str, value))}"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return f"{type(value).__name__} {value!r}" if value is not None else "null"


def _check_obj(data: Any, section: Mapping[str, Field], path: str, file: Path | None) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        raise _fail(path, "a mapping", data, file)
    unknown = [str(k) for k in data if k not in section]
    if unknown:
        where = f"{path}." if path else ""
        raise SchemaError(
            f"{where}{unknown[0]}: unknown key; expected one of {', '.join(section)}", file=file
        )
    out: dict[str, Any] = {}
    for key, spec in section.items():
        sub = f"{path}.{key}" if path else key
        if key not in data:
            if spec.required:
                raise SchemaError(f"{sub}: required key is missing ({spec.doc})", file=file)
            out[key] = _default(spec, sub, file)
            continue
        out[key] = _check_value(data[key], spec, sub, file)
    return out


def _default(spec: Field, path: str, file: Path | None) -> Any:
    if spec.type == "obj" and spec.default is not None and spec.sub is not None:
        return _check_obj(spec.default, spec.sub, path, file)
    if isinstance(spec.default, dict | list):
        return type(spec.default)(spec.default)
    return spec.default


def _check_value(value: Any, spec: Field, path: str, file: Path | None) -> Any:
    if value is None:
        if spec.required and not spec.nullable:
            raise _fail(path, f"a {spec.type} value", value, file)
        return _default(spec, path, file) if spec.type in ("obj", "scalars") else None
    kind = spec.type
    if kind == "str":
        if not isinstance(value, str) or (not value and not spec.empty):
            raise _fail(path, "a string" if spec.empty else "a non-empty string", value, file)
        if spec.names:
            _check_name(value, path, file)
        return value
    if kind in ("int", "float"):
        return _check_number(value, spec, path, file)
    if kind == "bool":
        if not isinstance(value, bool):
            raise _fail(path, "true or false", value, file)
        return value
    if kind == "enum":
        if value not in spec.choices:
            raise _fail(path, f"one of {', '.join(spec.choices)}", value, file)
        return value
    if kind == "obj":
        if spec.shorthand is not None and isinstance(value, str):
            value = {spec.shorthand: value}
        if spec.sub is None:
            raise _fail(path, "a mapping", value, file)
        return _check_obj(value, spec.sub, path, file)
    if kind == "map":
        if not isinstance(value, Mapping) or (not value and not spec.empty):
            expected = "a mapping of names" if spec.empty else "a non-empty mapping of names"
            raise _fail(path, expected, value, file)
        if spec.item is None:
            raise _fail(path, "a mapping", value, file)
        if spec.names:
            for k in value:
                _check_name(k, f"{path}.{k}", file)
        return {str(k): _check_item(v, spec.item, f"{path}.{k}", file) for k, v in value.items()}
    if kind == "list":
        if not isinstance(value, list):
            raise _fail(path, "a list", value, file)
        if spec.item is None:
            raise _fail(path, "a list", value, file)
        return [_check_item(v, spec.item, f"{path}[{i}]", file) for i, v in enumerate(value)]
    if kind == "scalars":
        if not isinstance(value, Mapping):
            raise _fail(path, "a mapping of names to values", value, file)
        for k, v in value.items():
            if not isinstance(v, str | int | float) or isinstance(v, bool):
                raise _fail(f"{path}.{k}", "a string or number", v, file)
            if isinstance(v, float) and not math.isfinite(v):
                raise _fail(f"{path}.{k}", "a finite number", v, file)
        return {str(k): v for k, v in value.items()}
    raise _fail(path, f"a value of internal type {kind}", value, file)


def _check_item(value: Any, spec: Field, path: str, file: Path | None) -> Any:
    """An entry of a map or list: ``null`` there is a mistake (``third_view:`` left empty), not a default."""
    if value is None and not spec.nullable:
        expected = {"obj": "a mapping", "str": "a string"}.get(spec.type, f"a {spec.type} value")
        raise _fail(path, expected, value, file)
    return _check_value(value, spec, path, file)


def _check_number(value: Any, spec: Field, path: str, file: Path | None) -> int | float:
    """An int or float within the field's bounds; NaN, infinities and huge values refused."""
    is_int = spec.type == "int"
    ok = isinstance(value, int) if is_int else isinstance(value, int | float)
    if isinstance(value, bool) or not ok:
        raise _fail(path, "an integer" if is_int else "a number", value, file)
    if isinstance(value, float) and not math.isfinite(value):
        raise _fail(path, "a finite number", value, file)
    bounds = _bounds(spec)
    if (spec.minimum is not None and value < spec.minimum) or (
        spec.maximum is not None and value > spec.maximum
    ):
        # str() of a huge int is slow (and refused past 4300 digits): show its size instead
        huge = isinstance(value, int) and abs(value) > 10**15
        digits = int(value.bit_length() * 0.30103) + 1 if huge else 0
        shown = f"an integer of about {digits} digits" if huge else _show(value)
        raise SchemaError(f"{path or '<top level>'}: expected a number {bounds}, found {shown}", file=file)
    return int(value) if is_int else float(value)


def _bounds(spec: Field) -> str:
    lo, hi = spec.minimum, spec.maximum
    if lo is not None and hi is not None:
        return f"from {lo:g} to {hi:g}"
    return f">= {lo:g}" if lo is not None else f"<= {hi:g}" if hi is not None else "(any)"


def _check_name(name: Any, path: str, file: Path | None) -> None:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise SchemaError(
            f"{path}: expected a name of {NAME_CHARS} (LeRobot feature keys become folder names), "
            f"found {_show(name)}",
            file=file,
        )


def json_schema() -> dict[str, Any]:
    """The rig schema as a JSON Schema (draft 2020-12) for editors and CI validators."""
    doc = _json_obj(RIG)
    doc["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    doc["$id"] = "https://tacdata.dev/schemas/rig.schema.json"
    doc["title"] = "tacdata rig schema"
    doc["description"] = "A declarative description of a teleop rig for `tacdata ingest`."
    return doc


def _json_obj(section: Mapping[str, Field]) -> dict[str, Any]:
    return {
        "type": "object",
        "additionalProperties": False,
        "required": [k for k, f in section.items() if f.required],
        "properties": {k: _json_field(f) for k, f in section.items()},
    }


def _json_field(spec: Field) -> dict[str, Any]:
    out: dict[str, Any]
    if spec.type == "str":
        out = {"type": "string", "minLength": 0 if spec.empty else 1}
    elif spec.type in ("int", "float"):
        out = {"type": "integer" if spec.type == "int" else "number"}
        if spec.minimum is not None:
            out["minimum"] = spec.minimum
        if spec.maximum is not None:
            out["maximum"] = spec.maximum
    elif spec.type == "bool":
        out = {"type": "boolean"}
    elif spec.type == "enum":
        out = {"enum": list(spec.choices)}
    elif spec.type == "obj":
        out = _json_obj(spec.sub or {})
        if spec.shorthand is not None:
            out = {"oneOf": [{"type": "string", "minLength": 1}, out]}
    elif spec.type == "map":
        out = {
            "type": "object",
            "minProperties": 0 if spec.empty else 1,
            "additionalProperties": _json_field(spec.item or Field("str")),
        }
        if spec.names:
            out["propertyNames"] = {"pattern": f"^{_NAME.pattern}$"}
    elif spec.type == "list":
        out = {"type": "array", "items": _json_field(spec.item or Field("str"))}
    else:
        out = {"type": "object", "additionalProperties": {"type": ["string", "number"]}}
    if not spec.required:
        out = (
            {"anyOf": [out, {"type": "null"}]}
            if "oneOf" not in out
            else {"oneOf": [*out["oneOf"], {"type": "null"}]}
        )
    if spec.doc:
        out["description"] = spec.doc
    if spec.default not in (None, {}, []):
        out["default"] = spec.default
    return out
