"""Load a rig schema from YAML: structural checks (:mod:`.spec`), then cross-references."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tacdata.canvas import Fit, TileKind
from tacdata.errors import SchemaError
from tacdata.schema.catalogue import shipped_schema, shipped_schemas, shipped_text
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
from tacdata.schema.spec import check
from tacdata.sources.base import StreamKind
from tacdata.yamldoc import parse_yaml

__all__ = ["DEFAULT_SCHEMA", "default_schema", "load_schema", "schema_from_dict"]

#: The shipped schema of the Flexiv Rizon 4 + InTac rig (package data).
DEFAULT_SCHEMA = "flexiv_intac.yaml"
_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def default_schema() -> RigSchema:
    """The shipped Flexiv Rizon 4 + two InTac S1 schema (works from an installed wheel)."""
    return _from_text(shipped_schema(DEFAULT_SCHEMA), file=Path(DEFAULT_SCHEMA))


def load_schema(path: Path | str) -> RigSchema:
    """Read and validate a rig schema YAML file, or a shipped schema by name (``tacdata schema list``).

    Raises:
        SchemaError: The file is missing, not YAML, or invalid (the message names the key).
    """
    path = Path(path)
    if not path.exists() and str(path) == path.name and path.suffix in ("", ".yaml"):
        text = shipped_text(path.name)
        if text is not None:
            return _from_text(text, file=Path(f"{path.name.removesuffix('.yaml')}.yaml"))
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        names = ", ".join(s.name for s in shipped_schemas())
        raise SchemaError(
            f"schema file {path} does not exist (use a path, or a shipped schema's name: {names})",
            file=path,
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SchemaError(f"cannot read schema file ({exc})", file=path) from exc
    return _from_text(text, file=path)


def _from_text(text: str, *, file: Path) -> RigSchema:
    return schema_from_dict(parse_yaml(text, file=file, what="schema"), file=file)


def schema_from_dict(data: Any, *, file: Path | None = None) -> RigSchema:
    """Validate a parsed schema document (e.g. the ``schema`` entry stored in ``meta/info.json``)."""
    doc = check(data, file=file)
    streams = {
        name: StreamSpec(
            name=name,
            kind=StreamKind(s["kind"]),
            key=s["key"],
            msg_field=s["field"],
            time_source=TimeSource(s["time_source"]) if s["time_source"] is not None else None,
            optional=s["optional"],
            units={k: str(v) for k, v in s["units"].items()},
            depth_max=s["depth_max"],
        )
        for name, s in doc["streams"].items()
    }
    features = {key: _feature(key, f, streams, file) for key, f in doc["features"].items()}
    for key, f in features.items():
        if f.shift is not None and (f.shift.of not in features or features[f.shift.of].shift is not None):
            raise SchemaError(
                f"features.{key}.shift.of: expected a feature with columns "
                f"({', '.join(k for k, v in features.items() if v.shift is None)}), found {f.shift.of!r}",
                file=file,
            )
    views = {name: _view(name, v, streams, file) for name, v in doc["views"].items()}
    if not features and not views:
        raise SchemaError(
            "features, views: expected numeric features, camera views or both, found neither", file=file
        )
    canvas = _canvas(doc["canvas"], views, features, file)
    schema = RigSchema(
        name=doc["name"],
        robot_type=doc["robot_type"],
        fps=doc["fps"],
        streams=streams,
        features=features,
        views=views,
        canvas=canvas,
        source=SourceSpec(
            layout=SourceLayout(doc["source"]["layout"]),
            episode_marker=doc["source"]["episode_marker"],
            options=dict(doc["source"]["options"]),
        ),
        task=_task(doc["task"], file),
        clock=_clock(doc["clock"], streams, file),
        alignment=AlignmentSpec(
            tolerance_s=doc["alignment"]["tolerance_s"],
            max_hold=doc["alignment"]["max_hold"],
            index_fallback=doc["alignment"]["index_fallback"],
            tables=doc["alignment"]["tables"],
        ),
        gripper_spec=_gripper(doc["gripper"], streams, file),
        description=doc["description"] or "",
        document=doc,
        path=file,
    )
    if schema.has_canvas:
        try:
            schema.canvas_layout  # noqa: B018 - builds and validates the layout
        except SchemaError as exc:
            raise SchemaError(f"canvas: {exc.message}", file=file) from exc
    return schema


def _table(name: str | None, where: str, streams: dict[str, StreamSpec], file: Path | None) -> StreamSpec:
    tables = [n for n, s in streams.items() if s.kind is StreamKind.TABLE]
    if name is None or name not in streams or streams[name].kind is not StreamKind.TABLE:
        raise SchemaError(
            f"{where}: expected a table stream ({', '.join(tables) or 'none declared'}), found {name!r}",
            file=file,
        )
    return streams[name]


def _feature(key: str, f: dict[str, Any], streams: dict[str, StreamSpec], file: Path | None) -> FeatureSpec:
    if (f["columns"] is None) == (f["shift"] is None):
        raise SchemaError(
            f"features.{key}: expected exactly one of `columns` or `shift`, found "
            f"{'both' if f['columns'] is not None else 'neither'}",
            file=file,
        )
    if f["shift"] is not None:
        return FeatureSpec(key=key, shift=ShiftSpec(of=f["shift"]["of"], steps=f["shift"]["steps"]))
    if not f["columns"]:
        raise SchemaError(f"features.{key}.columns: expected at least one column, found none", file=file)
    columns = []
    for i, c in enumerate(f["columns"]):
        stream = _table(c["stream"] or f["stream"], f"features.{key}.columns[{i}].stream", streams, file)
        columns.append(
            ColumnSpec(
                stream=stream.name,
                column=c["column"],
                name=c["name"] or c["column"],
                unit=c["unit"] or stream.units.get(c["column"]),
                scale=c["scale"],
                offset=c["offset"],
            )
        )
    names = [c.name for c in columns]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise SchemaError(f"features.{key}.columns: value name {dup!r} appears twice", file=file)
    return FeatureSpec(key=key, columns=tuple(columns), dtype=f["dtype"])


def _view(name: str, v: dict[str, Any], streams: dict[str, StreamSpec], file: Path | None) -> ViewSpec:
    kind = TileKind(v["kind"])
    stream = streams.get(v["stream"])
    if stream is None or stream.kind is StreamKind.TABLE:
        videos = [n for n, s in streams.items() if s.kind is not StreamKind.TABLE]
        raise SchemaError(
            f"views.{name}.stream: expected a camera or tactile stream ({', '.join(videos)}), "
            f"found {v['stream']!r}",
            file=file,
        )
    if kind is TileKind.TACTILE and "tactile" not in name:
        raise SchemaError(
            f"views.{name}: tactile view names must contain 'tactile' (upstream's loader finds "
            f"tactile features by name), found {name!r}",
            file=file,
        )
    if kind is TileKind.VISUAL and "tactile" in name:
        raise SchemaError(f"views.{name}: a visual view name must not contain 'tactile'", file=file)
    fit = Fit(v["fit"]) if v["fit"] else (Fit.CROP if kind is TileKind.VISUAL else Fit.STRETCH)
    return ViewSpec(name=name, stream=stream.name, key=stream.key, kind=kind, fit=fit)


def _canvas(
    c: dict[str, Any] | None, views: dict[str, ViewSpec], features: dict[str, FeatureSpec], file: Path | None
) -> CanvasSpec:
    if c is None:  # no canvas: every view is stored as its own video feature
        return CanvasSpec()
    for part, kind in (("visual", TileKind.VISUAL), ("tactile", TileKind.TACTILE)):
        for i, name in enumerate(c[part]):
            if name not in views or views[name].kind is not kind:
                have = [n for n, v in views.items() if v.kind is kind]
                raise SchemaError(
                    f"canvas.{part}[{i}]: expected a {kind.value} view ({', '.join(have) or 'none'}), "
                    f"found {name!r}",
                    file=file,
                )
    if not c["visual"] and not c["tactile"]:
        raise SchemaError("canvas: expected at least one view, found none", file=file)
    if c["feature"] in features:
        raise SchemaError(f"canvas.feature: {c['feature']!r} is also a numeric feature", file=file)
    return CanvasSpec(
        feature=c["feature"],
        view_size=c["view_size"],
        tactile_size=c["tactile_size"],
        visual=tuple(c["visual"]),
        tactile=tuple(c["tactile"]),
    )


def _task(t: dict[str, Any], file: Path | None) -> TaskSpec:
    if t["metadata_key"] is None and t["fixed"] is None:
        raise SchemaError("task: expected `metadata_key` or `fixed`, found neither", file=file)
    if t["metadata_key"] is not None and t["fixed"] is not None:
        raise SchemaError("task: expected one of `metadata_key` or `fixed`, found both", file=file)
    return TaskSpec(metadata_key=t["metadata_key"], fixed=t["fixed"], default=t["default"])


def _clock(c: dict[str, Any], streams: dict[str, StreamSpec], file: Path | None) -> ClockSpec:
    if (c["stream"] is None) == (c["rate"] is None):
        raise SchemaError(
            "clock: expected exactly one of `stream` (a table) or `rate` (Hz), found "
            f"{'both' if c['stream'] is not None else 'neither'}",
            file=file,
        )
    if c["stream"] is not None and c["stream"] not in streams:
        raise SchemaError(
            f"clock.stream: expected a stream ({', '.join(streams)}), found {c['stream']!r}", file=file
        )
    return ClockSpec(stream=c["stream"], rate=c["rate"])


def _gripper(
    g: dict[str, Any] | None, streams: dict[str, StreamSpec], file: Path | None
) -> GripperSpec | None:
    if g is None:
        return None
    stream = _table(g["stream"], "gripper.stream", streams, file)
    if g["scale"] is not None:
        scale = g["scale"]
    elif g["unit"] in _METRES:
        scale = _METRES[g["unit"]]
    else:
        raise SchemaError(
            "gripper.scale: required for unit `normalized` (metres at 1.0, e.g. 0.1), found none", file=file
        )
    return GripperSpec(
        stream=stream.name, key=stream.key, column=g["column"], unit=g["unit"], scale_to_m=scale
    )
