"""The catalogue of shipped rig schemas: package data, each usable by name (``--schema NAME``).

The YAML files live in ``tacdata/data/`` (so they ship in the wheel); ``schemas/`` at the
repository root points there. This module is the one place that knows where they are.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable

import yaml

from tacdata.errors import SchemaError

__all__ = ["ShippedSchema", "shipped_schema", "shipped_schemas", "shipped_text"]


@dataclass(frozen=True)
class ShippedSchema:
    """One shipped schema: its name (the file stem) and its one-line description."""

    name: str
    description: str


def _folder() -> Traversable:
    return resources.files("tacdata").joinpath("data")


def shipped_schemas() -> list[ShippedSchema]:
    """Every shipped schema, sorted by name."""
    out = []
    for entry in sorted(_folder().iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".yaml"):
            continue
        try:
            doc = yaml.safe_load(entry.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError:
            doc = {}
        text = doc.get("description") if isinstance(doc, dict) else None
        out.append(ShippedSchema(entry.name.removesuffix(".yaml"), str(text or "").strip()))
    return out


def shipped_text(name: str) -> str | None:
    """The YAML text of the shipped schema ``name`` (``.yaml`` optional), or ``None``."""
    entry = _folder().joinpath(f"{name.removesuffix('.yaml')}.yaml")
    return entry.read_text(encoding="utf-8") if entry.is_file() else None


def shipped_schema(name: str) -> str:
    """The YAML text of a shipped schema.

    Raises:
        SchemaError: No shipped schema has that name (the message lists them).
    """
    text = shipped_text(name)
    if text is None:
        names = ", ".join(s.name for s in shipped_schemas())
        raise SchemaError(f"no shipped schema named {name!r} (shipped: {names}; `tacdata schema list`)")
    return text
