"""Options of message-based sources (MCAP, bags): time source per stream, episode splitting.

The rig schema's ``source`` section maps onto :class:`SourceOptions` through
:meth:`SourceOptions.from_mapping`; unknown keys are refused with the list of known ones.
"""

from __future__ import annotations

import enum
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from tacdata.errors import SchemaError

__all__ = ["SourceOptions", "TimeSource", "TruncatedPolicy", "schema_source_options"]


class TimeSource(enum.Enum):
    """Which clock timestamps a message.

    ``header``: the message's own stamp (``header.stamp`` for ROS, ``timestamp`` for Foxglove
    types), falling back to the log time for messages without one or with a zero stamp.
    ``log``: when the recorder wrote the message. ``publish``: when it was published (MCAP only;
    bags store one time, so ``publish`` equals ``log`` there).
    """

    HEADER = "header"
    LOG = "log"
    PUBLISH = "publish"


class TruncatedPolicy(enum.Enum):
    """What to do with a recording cut short (an MCAP without its footer, a ROS 1 bag without its
    index, a ROS 2 bag its recorder did not close): refuse it, or read what is complete."""

    ERROR = "error"
    RECOVER = "recover"


@dataclass(frozen=True)
class SourceOptions:
    """How to read a message-based recording.

    Attributes:
        time_source: Default clock of every stream.
        time_sources: Per-topic clock, overriding ``time_source``.
        episode_marker: Topic that splits one recording into episodes: a ``std_msgs/Bool``
            (rising edge starts, falling edge stops) or ``std_msgs/String`` (``start``/``stop``).
            ``None``: each file or bag is one episode.
        task_topic: ``std_msgs/String`` topic whose last message in an episode is its task
            (stored as metadata ``task`` and ``language_instruction``).
        metadata_topic: ``std_msgs/String`` topic holding a JSON object of episode metadata
            (the synthetic exporters write ``/metadata``); ignored when absent.
        truncated: Policy for recordings cut short (:class:`TruncatedPolicy`).
        depth_max: Per topic of 16-bit depth images, the raw value stored as white (8-bit
            video keeps ``min(value, depth_max) * 255 // depth_max``).
        numeric_topics: Topics read as numeric tables whatever their message type: a type
            tacdata does not know (a rig's own ``franka_msgs/FrankaState``) gives every number
            in it as a column named by field path (``q[0]``, ``gripper/width``). Set from the
            rig schema's ``kind: table`` streams.
        msg_paths: Folders holding ROS message packages (``<package>/msg/<Name>.msg``, found
            anywhere below each folder, a workspace's ``src`` for one) for the types a bag does
            not define: ROS 2 ``.db3`` bags of Humble and earlier store no definitions, and some
            ROS 1 tools write empty ones. A list, or one string of folders separated by ``:``
            as in ``PATH`` (a schema's ``source.options`` takes the string); in a schema,
            relative folders are from the schema file's folder.
    """

    time_source: TimeSource = TimeSource.HEADER
    time_sources: Mapping[str, TimeSource] = field(default_factory=dict)
    episode_marker: str | None = None
    task_topic: str | None = None
    metadata_topic: str | None = "/metadata"
    truncated: TruncatedPolicy = TruncatedPolicy.ERROR
    depth_max: Mapping[str, int] = field(default_factory=dict)
    numeric_topics: frozenset[str] = frozenset()
    msg_paths: tuple[str, ...] = ()

    def time_source_of(self, topic: str) -> TimeSource:
        """The clock used for ``topic``."""
        return self.time_sources.get(topic, self.time_source)

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any] | SourceOptions | None) -> SourceOptions:
        """Build options from a plain mapping (a schema's ``source`` section).

        Raises:
            SchemaError: Unknown key or a value of the wrong kind; the message names the key.
        """
        if options is None:
            return cls()
        if isinstance(options, SourceOptions):
            return options
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise SchemaError(
                f"unknown source option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}",
                stream="source",
            )
        kwargs: dict[str, Any] = {}
        for key, value in options.items():
            if key == "time_source":
                kwargs[key] = _enum(TimeSource, value, key)
            elif key == "time_sources":
                if not isinstance(value, Mapping):
                    raise SchemaError(f"time_sources must map topics to {_choices(TimeSource)}", stream=key)
                kwargs[key] = {str(t): _enum(TimeSource, v, f"time_sources[{t}]") for t, v in value.items()}
            elif key == "depth_max":
                if not isinstance(value, Mapping):
                    raise SchemaError("depth_max must map topics to raw 16-bit values", stream=key)
                kwargs[key] = {str(t): int(v) for t, v in value.items()}
            elif key == "numeric_topics":
                if isinstance(value, str) or not all(isinstance(t, str) for t in value or ()):
                    raise SchemaError("numeric_topics must be a list of topic names", stream=key)
                kwargs[key] = frozenset(value or ())
            elif key == "msg_paths":
                paths = _folders(value)
                if not all(isinstance(v, str) for v in paths):
                    raise SchemaError("msg_paths must be a folder or a list of folders", stream=key)
                kwargs[key] = tuple(paths)
            elif key == "truncated":
                kwargs[key] = _enum(TruncatedPolicy, value, key)
            else:
                if value is not None and not isinstance(value, str):
                    raise SchemaError(f"{key} must be a topic name, found {value!r}", stream=key)
                kwargs[key] = value
        return cls(**kwargs)


def _folders(value: Any) -> list[Any]:
    """``msg_paths`` as a list: one string holds folders separated like ``PATH`` (``a:b``)."""
    if isinstance(value, str):
        return [p for p in value.split(os.pathsep) if p]
    return list(value or ())


def _enum(kind: type[enum.Enum], value: Any, key: str) -> Any:
    if isinstance(value, kind):
        return value
    try:
        return kind(str(value).lower())
    except ValueError:
        raise SchemaError(f"{key}: expected one of {_choices(kind)}, found {value!r}", stream=key) from None


def _choices(kind: type[enum.Enum]) -> str:
    return ", ".join(str(m.value) for m in kind)


def schema_source_options(schema: Any) -> dict[str, Any]:
    """Reader options from a rig schema (``tacdata.schema.RigSchema``) for ``open_episodes``.

    Merges ``source.options``, ``source.episode_marker``, each stream's ``time_source``
    (keyed by its topic) and the topics of its table streams (``numeric_topics``). Pass the
    result as ``open_episodes(path, options=...)``.
    """
    source = schema.source
    options: dict[str, Any] = dict(source.options)
    if source.episode_marker:
        options["episode_marker"] = source.episode_marker
    depth = {s.key: s.depth_max for s in schema.streams.values() if getattr(s, "depth_max", None)}
    if depth:
        options["depth_max"] = depth
    folder = getattr(schema, "path", None)
    if options.get("msg_paths") and folder is not None:  # relative to the schema file, as users write them
        options["msg_paths"] = [str(Path(folder).parent / p) for p in _folders(options["msg_paths"])]
    tables = {s.key for s in schema.streams.values() if getattr(s.kind, "value", s.kind) == "table"}
    options["numeric_topics"] = sorted(tables | set(options.get("numeric_topics", ())))
    options["time_sources"] = {
        s.key: getattr(s.time_source, "value", s.time_source)
        for s in schema.streams.values()
        if s.time_source is not None  # None: the reader's default (header stamp when present)
    }
    return options
