"""Rig kinds beyond the canvas rig, and numbers and names refused before they reach a writer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from tacdata.errors import SchemaError
from tacdata.schema import load_schema, schema_from_dict
from tacdata.sources.base import StreamKind

CAMERA_ONLY: dict[str, Any] = {
    "name": "cams",
    "robot_type": "none",
    "fps": 30,
    "source": {"layout": "rosbag"},
    "task": {"fixed": "look"},
    "clock": {"stream": "color"},
    "streams": {
        "color": {"kind": "camera", "key": "/color"},
        "depth": {"kind": "camera", "key": "/depth"},
    },
    "views": {"color": {"stream": "color", "kind": "visual"}, "depth": {"stream": "depth", "kind": "visual"}},
}
_NAN = float("nan")
JOINTS_ONLY: dict[str, Any] = {
    "name": "joints",
    "robot_type": "kuka",
    "fps": 100,
    "task": {"fixed": "move"},
    "clock": {"rate": 100},
    "streams": {"joints": {"kind": "table", "key": "/joint_states"}},
    "features": {"observation.state": {"stream": "joints", "columns": ["position/a1"]}},
}


def _write(tmp_path: Path, doc: Any) -> Path:
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False) if not isinstance(doc, str) else doc)
    return path


def test_camera_only_and_joint_only_rigs_load_without_a_canvas() -> None:
    cams = schema_from_dict(CAMERA_ONLY)
    assert not cams.has_canvas and cams.features == {} and cams.clock_kind is StreamKind.CAMERA
    with pytest.raises(SchemaError, match="has no canvas"):
        cams.canvas_layout  # noqa: B018
    joints = schema_from_dict(JOINTS_ONLY)
    assert joints.views == {} and not joints.has_canvas and joints.clock.rate == 100
    # a schema without `description` round-trips through the document stored with a dataset
    assert joints.description == "" and schema_from_dict(joints.to_dict()) == joints
    # datasets written before this fix store `description: ""`; they still load
    assert schema_from_dict({**JOINTS_ONLY, "description": ""}).description == ""


def test_a_rig_with_neither_features_nor_views_is_refused() -> None:
    doc = {**JOINTS_ONLY, "features": {}}
    with pytest.raises(SchemaError, match="expected numeric features, camera views or both, found neither"):
        schema_from_dict(doc)


def _edited(base: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    import copy

    doc = copy.deepcopy(base)
    *parents, last = path.split(".")
    node = doc
    for p in parents:
        node = node.setdefault(p, {})
    node[last] = value
    return doc


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("alignment.tolerance_s", _NAN, r"alignment.tolerance_s: expected a finite number, found float nan"),
        ("alignment.tolerance_s", float("inf"), r"alignment.tolerance_s: expected a finite number"),
        ("alignment.tolerance_s", 1e300, r"alignment.tolerance_s: expected a number from 0 to 3600"),
        ("fps", 10**40, r"fps: expected a number from 1 to 100000, found an integer of about 41 digits"),
        ("alignment.max_hold", 1e30, r"alignment.max_hold: expected an integer, found float 1e\+30"),
        ("canvas", {"visual": ["color"], "view_size": 10**9}, r"canvas.view_size: expected a number from 16"),
        ("canvas", {"visual": ["color"], "view_size": 1e9}, r"canvas.view_size: expected an integer"),
        ("source.options", {"x": float("inf")}, r"source.options.x: expected a finite number"),
    ],
)
def test_numbers_must_be_finite_and_in_range(path: str, value: Any, message: str) -> None:
    with pytest.raises(SchemaError, match=message):
        schema_from_dict(_edited(CAMERA_ONLY, path, value))


@pytest.mark.parametrize(
    ("feature", "value", "message"),
    [
        (
            "observation.state",
            {"stream": "joints", "columns": [{"column": "a", "scale": _NAN}]},
            r"features.observation.state.columns\[0\].scale: expected a finite number",
        ),
        (
            "action",
            {"shift": {"of": "observation.state", "steps": 1e30}},
            r"features.action.shift.steps: expected an integer, found float 1e\+30",
        ),
        (
            "observation.state",
            {"stream": "joints", "columns": [{"column": "a", "offset": 1e300}]},
            r"offset: expected a number from -1e\+12 to 1e\+12",
        ),
    ],
)
def test_feature_numbers_are_checked(feature: str, value: Any, message: str) -> None:
    doc = _edited(JOINTS_ONLY, "features", {**JOINTS_ONLY["features"], feature: value})
    with pytest.raises(SchemaError, match=message):
        schema_from_dict(doc)
    with pytest.raises(SchemaError, match=r"clock.rate: expected a finite number"):
        schema_from_dict(_edited(JOINTS_ONLY, "clock", {"rate": float("inf")}))


def test_yaml_nan_inf_and_5000_digit_integers_name_the_key(tmp_path: Path) -> None:
    text = yaml.safe_dump(JOINTS_ONLY, sort_keys=False)
    nan = text.replace("columns:\n    - position/a1", "columns:\n    - {column: position/a1, scale: .nan}")
    with pytest.raises(SchemaError, match=r"columns\[0\].scale: expected a finite number, found float nan"):
        load_schema(_write(tmp_path, nan))
    with pytest.raises(SchemaError, match=r"clock.rate: expected a finite number, found float inf"):
        load_schema(_write(tmp_path, text.replace("rate: 100", "rate: .inf")))
    with pytest.raises(SchemaError, match=r"a value cannot be read .*digits") as info:
        load_schema(_write(tmp_path, text.replace("fps: 100", "fps: " + "9" * 5000)))
    assert info.value.file == str(tmp_path / "rig.yaml") and len(str(info.value)) < 400


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("streams", {"a/b": {"kind": "camera", "key": "/c"}}, r"streams.a/b: expected a name of letter"),
        ("views", {"my view": {"stream": "color", "kind": "visual"}}, r"views.my view: expected a name"),
        ("canvas", {"feature": "obs/canvas", "visual": ["color"]}, r"canvas.feature: expected a name"),
    ],
)
def test_names_are_limited_to_what_lerobot_accepts(path: str, value: Any, message: str) -> None:
    with pytest.raises(SchemaError, match=message):
        schema_from_dict(_edited(CAMERA_ONLY, path, value))
