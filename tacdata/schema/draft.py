"""A first rig schema drafted from what ``tacdata inspect`` found in a recording.

A new rig's user knows their topics but not tacdata's schema keys; ``tacdata schema draft
RECORDING`` writes a schema that already validates and ingests, with every guess said in its
header so the user knows what to check. The guesses, each a named option of
:class:`DraftOptions`:

- **streams**: every readable camera, tactile and numeric topic with at least
  ``min_messages`` messages (fewer cannot be aligned: they are listed as left out). A video
  topic whose name contains one of ``tactile_hints`` is tactile.
- **time source**: a topic whose header stamps sit more than ``log_time_after_s`` from its log
  times (epoch stamps in a bag logged from 0, a publisher that reuses a stamp) is timed by log
  time; other stamped topics by header.
- **clock**: the numeric table with the most messages (a robot's state topic), resampled to a
  ``max_fps`` grid when it runs faster; without tables, the camera with the most frames.
- **features**: the clock table's joint positions as ``observation.state`` (velocities as
  ``observation.velocity``), a table whose name contains one of ``command_hints`` as
  ``action`` (else the next state, upstream TacPAC's convention), other tables as
  ``observation.<stream>``.
- **gripper**: the first column whose name contains one of ``gripper_hints``.
- **views / canvas**: one view per camera and tactile stream, tiled on a canvas when there is a
  view; 16-bit depth gets ``depth_max`` (``depth_max`` raw units shown white).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from tacdata.errors import SchemaError
from tacdata.sources.messages.types import MessageKind, message_kind, normalize_type

if TYPE_CHECKING:
    from tacdata.inspect import FileReport, InspectReport, TopicReport

__all__ = ["DraftOptions", "SchemaDraft", "draft_schema"]

_DEPTH_FORMATS = ("mono16", "16uc1", "16sc1", "z16")
#: Path parts that name a topic's message rather than its sensor (dropped from stream names).
_GENERIC_PARTS = frozenset(
    {"image", "data", "image_raw", "raw", "compressed", "image_color", "image_rect", "camera", "cameras"}
)


@dataclass(frozen=True)
class DraftOptions:
    """The rules a draft follows (see the module docstring)."""

    min_messages: int = 2
    log_time_after_s: float = 0.5
    max_fps: int = 100
    depth_max: int = 4000
    tactile_hints: tuple[str, ...] = ("tactile", "gelsight", "digit", "9dtact", "intac", "gel_", "xela")
    command_hints: tuple[str, ...] = ("command", "cmd", "target", "leader", "action", "desired")
    gripper_hints: tuple[str, ...] = ("gripper", "finger", "width")
    #: ``source.options.msg_paths`` of the draft (as the schema file will read them).
    msg_paths: tuple[str, ...] = ()


@dataclass(frozen=True)
class SchemaDraft:
    """A drafted schema: its document and the notes that explain each guess."""

    document: dict[str, Any]
    notes: list[str]
    source: Path

    def to_yaml(self) -> str:
        """The schema as YAML, the notes as a comment header."""
        head = [
            f"# Drafted by `tacdata schema draft` from {self.source}.",
            "# Every guess is listed here: check them against your rig, then",
            f"#   tacdata schema check THIS.yaml && tacdata ingest {self.source} --schema THIS.yaml --out DS",
            *(f"# - {line}" for line in self.notes),
        ]
        body = yaml.safe_dump(self.document, sort_keys=False, default_flow_style=None, width=100)
        return "\n".join(head) + "\n" + body


def draft_schema(
    report: InspectReport, *, name: str | None = None, options: DraftOptions | None = None
) -> SchemaDraft:
    """Draft a rig schema from an inspected recording (the first file with readable topics).

    Raises:
        SchemaError: No file has a topic tacdata can align (2+ messages of a camera or table).
    """
    opts = options or DraftOptions()
    for file in report.files:
        topics = [t for t in file.topics if t.stream in ("camera", "tactile", "table") and not t.problem]
        if any(t.count >= opts.min_messages for t in topics):
            return _Drafter(file, opts).draft(name, Path(report.path))
    unreadable = next((f"{f.errors[0]}; " for f in report.files if f.errors), "")  # why, when it is known
    numbers = [t.topic for f in report.files for t in f.topics if t.stream == "numbers"]
    hint = (
        f"; {', '.join(numbers[:4])} {'are' if len(numbers) > 1 else 'is'} of a type tacdata does not "
        "know: write a schema declaring it a `kind: table` stream to read its numbers"
        if numbers
        else ""
    )
    raise SchemaError(
        f"{unreadable}no camera, tactile or numeric topic with {opts.min_messages}+ messages to draft a "
        f"schema from (`tacdata inspect` lists what is there and what tacdata reads){hint}",
        file=Path(report.path),
    )


class _Drafter:
    def __init__(self, file: FileReport, options: DraftOptions) -> None:
        self.file = file
        self.opts = options
        self.notes: list[str] = []
        self.streams: dict[str, dict[str, Any]] = {}
        self.topics: dict[str, TopicReport] = {}  # stream name -> its topic

    def draft(self, name: str | None, given: Path) -> SchemaDraft:
        path = Path(self.file.path)
        if path != given:
            self.notes.append(f"drafted from {path}, the first of the files under {given}")
        self._add_streams()
        clock, fps = self._clock()
        features = self._features(clock.get("stream"))
        views = self._views()
        layout = "mcap" if self.file.format == "mcap" else "rosbag"
        doc: dict[str, Any] = {
            "name": name or _name(given.stem),
            "description": f"Drafted from {path.name}",
            "robot_type": "unknown",
            "fps": fps,
            "source": {"layout": layout, **self._source_options()},
            "task": {"fixed": path.stem},
            "clock": clock,
            "alignment": self._alignment(fps),
            "streams": self.streams,
        }
        if features:
            doc["features"] = features
        gripper = self._gripper()
        if gripper:
            doc["gripper"] = gripper
        if views:
            doc["views"] = views
            visual = [v for v, spec in views.items() if spec["kind"] == "visual"]
            tactile = [v for v, spec in views.items() if spec["kind"] == "tactile"]
            doc["canvas"] = {"visual": visual, "tactile": tactile}
            self.notes.append(
                f"canvas: {len(visual)} visual and {len(tactile)} tactile tiles; delete `canvas` to store "
                "each view as its own video feature instead"
            )
        drafted = {topic.topic for topic in self.topics.values()}
        numbers = [
            t for t in self.file.topics if t.stream == "numbers" and not t.problem and t.topic not in drafted
        ]
        for t in numbers[:8]:
            self.notes.append(
                f"{t.topic} ({t.msgtype}) is a type tacdata does not know; declared a `kind: table` stream "
                f"it gives {len(t.columns)} columns by field path ({', '.join(t.columns[:3])}, ...)"
            )
        self.notes.append("task: the file name as a fixed text; use `metadata_key` or `fixed` for yours")
        self.notes.append("robot_type: unknown; set your robot's (LeRobot `robot_type`)")
        return SchemaDraft(doc, self.notes, given)

    def _source_options(self) -> dict[str, Any]:
        options = dict(self._truncated().get("options", {}))
        if self.opts.msg_paths:
            options["msg_paths"] = os.pathsep.join(self.opts.msg_paths)
            self.notes.append("source: msg_paths, the message definitions the recording lacks")
        return {"options": options} if options else {}

    def _truncated(self) -> dict[str, Any]:
        """``options: {truncated: recover}`` for a recording its recorder did not finish."""
        if not self.file.facts.get("truncated"):
            return {}
        why = self.file.facts.get("damage") or "the recording was cut short (recorder interrupted)"
        self.notes.append(
            f"source: truncated: recover, since {why}; it reads every complete message and cuts the "
            "episode at its last complete control tick (remove it to refuse damaged recordings)"
        )
        return {"options": {"truncated": "recover"}}

    def _add_streams(self) -> None:
        left_out = []
        for topic in self.file.topics:
            lowered = topic.topic.lower()
            # a type tacdata does not know is drafted only when named like a gripper: the
            # gripper width drives phases, and drivers often publish it in their own status type
            gripper = topic.stream == "numbers" and any(h in lowered for h in self.opts.gripper_hints)
            if (topic.stream not in ("camera", "tactile", "table") and not gripper) or topic.problem:
                continue
            if topic.count < self.opts.min_messages:
                left_out.append(f"{topic.topic} ({topic.count} message{'s' if topic.count != 1 else ''})")
                continue
            kind = "table" if gripper else topic.stream
            if gripper:
                self.notes.append(
                    f"{topic.topic} ({topic.msgtype}): a type tacdata does not know, named like a gripper, "
                    f"read by its numbers ({len(topic.columns)} columns by field path)"
                )
            if kind == "camera" and any(h in lowered for h in self.opts.tactile_hints):
                kind = "tactile"
            spec: dict[str, Any] = {"kind": kind, "key": topic.topic}
            if topic.stamp_offset_s is not None:
                far = abs(topic.stamp_offset_s) > self.opts.log_time_after_s
                spec["time_source"] = "log" if far else "header"
                if far:
                    self.notes.append(
                        f"{topic.topic}: header stamps are {topic.stamp_offset_s:+.3f} s from log times, "
                        "so it is timed by log time"
                    )
            # raw mono16, or image_transport's png of it ("16UC1; png compressed")
            if (topic.pixel_format or "").lower().split(";")[0].strip() in _DEPTH_FORMATS:
                spec["depth_max"] = self.opts.depth_max
                self.notes.append(
                    f"{topic.topic}: 16-bit depth; depth_max {self.opts.depth_max} raw units (4 m in mm) "
                    "become white in the 8-bit video"
                )
            name = self._unique(_stream_name(topic.topic))
            self.streams[name], self.topics[name] = spec, topic
        if left_out:
            more = f", and {len(left_out) - 5} more" if len(left_out) > 5 else ""
            self.notes.append(f"left out (too few messages to align): {', '.join(left_out[:5])}{more}")
        if not self.streams:
            raise SchemaError(f"{self.file.path}: no topic to draft from", file=Path(self.file.path))

    def _unique(self, base: str) -> str:
        name, n = base, 2
        while name in self.streams:
            name, n = f"{base}_{n}", n + 1
        return name

    def _clock(self) -> tuple[dict[str, Any], int]:
        tables = [s for s, spec in self.streams.items() if spec["kind"] == "table"]
        cameras = [s for s, spec in self.streams.items() if spec["kind"] != "table"]
        # the robot's measured state ticks the clock: joint states first, commands last
        pool = tables or cameras
        best = max(
            pool,
            key=lambda s: (
                not self._is_command(s),
                self._has_positions(s),
                self.topics[s].count,
                -pool.index(s),
            ),
        )
        rate = self.topics[best].rate_hz or 1.0
        if rate > self.opts.max_fps * 1.05:
            self.notes.append(
                f"clock: {best} runs at {rate:.1f} Hz, resampled to a {self.opts.max_fps} Hz grid "
                "(`clock: {stream: ...}` keeps every row)"
            )
            return {"rate": self.opts.max_fps}, self.opts.max_fps
        self._overlap(best)
        fps = max(1, round(rate))
        what = (
            "robot state table (joint positions, most rows, not a command)"
            if tables
            else "camera with the most frames (no numeric table)"
        )
        self.notes.append(f"clock: {best}, the {what}, measured {rate:.2f} Hz, so fps {fps}")
        return {"stream": best}, fps

    def _is_command(self, stream: str) -> bool:
        topic = self.topics[stream]
        trajectory = normalize_type(topic.msgtype) == "trajectory_msgs/JointTrajectory"  # a command by type
        return trajectory or any(h in topic.topic.lower() for h in self.opts.command_hints)

    def _has_positions(self, stream: str) -> tuple[bool, bool]:
        """Whether a table has positions, then whether they are joints: between tables with
        positions, a joint state wins over a pose (which has ``position/x`` too)."""
        topic = self.topics[stream]
        joints = message_kind(topic.msgtype) is MessageKind.JOINT_STATE
        return bool(_field_columns(topic.columns, "position")), joints

    def _overlap(self, clock: str) -> None:
        """Say which streams' log-time ranges miss the clock's: their frames cannot be aligned."""
        c = self.topics[clock]
        if c.first_s is None or c.last_s is None:
            return
        for s, topic in self.topics.items():
            if s == clock or topic.first_s is None or topic.last_s is None:
                continue
            if topic.first_s > c.last_s or topic.last_s < c.first_s:
                self.notes.append(
                    f"{topic.topic} ({topic.first_s:.3f}..{topic.last_s:.3f} s) does not overlap the clock "
                    f"{c.topic} ({c.first_s:.3f}..{c.last_s:.3f} s): ingest will refuse it unless "
                    "alignment.tolerance_s covers the gap; or leave it out"
                )

    def _alignment(self, fps: int) -> dict[str, Any]:
        slowest = min(
            (self.topics[s].rate_hz or 0.0 for s, spec in self.streams.items() if spec["kind"] != "table"),
            default=0.0,
        )
        # a camera slower than the clock holds each frame over several ticks
        hold = max(3, math.ceil(fps / slowest) + 1) if slowest > 0 else 3
        return {"max_hold": hold}

    def _features(self, clock: str | None) -> dict[str, Any]:
        tables = [s for s, spec in self.streams.items() if spec["kind"] == "table"]
        if not tables:
            self.notes.append("no numeric table: a dataset of videos only")
            return {}
        commands = [s for s in tables if self._is_command(s)]
        measured = [s for s in tables if s not in commands] or tables
        state = clock if clock in measured else max(measured, key=self._has_positions)
        features: dict[str, Any] = {}
        positions = _field_columns(self.topics[state].columns, "position")
        features["observation.state"] = _columns_of(state, positions or self.topics[state].columns)
        velocities = _field_columns(self.topics[state].columns, "velocity")
        if velocities:
            features["observation.velocity"] = _columns_of(state, velocities)
        if commands:
            cmd = commands[0]
            columns = _field_columns(self.topics[cmd].columns, "position") or self.topics[cmd].columns
            features["action"] = _columns_of(cmd, columns)
            self.notes.append(f"action: the columns of {cmd} (its name says command)")
        else:
            features["action"] = {"shift": {"of": "observation.state", "steps": 1}}
            self.notes.append("action: the next state (upstream TacPAC's convention; no command topic found)")
        for s in tables:
            if s not in (state, *commands[:1]) and self.topics[s].columns:
                features[f"observation.{s}"] = _columns_of(s, self.topics[s].columns)
        self.notes.append(f"observation.state: the positions of {state}")
        return features

    def _gripper(self) -> dict[str, Any] | None:
        for s, spec in self.streams.items():
            if spec["kind"] != "table":
                continue
            for column in self.topics[s].columns:
                if any(h in column.lower() for h in self.opts.gripper_hints) and not column.startswith(
                    ("velocity/", "effort/")
                ):
                    self.notes.append(
                        f"gripper: {s} column {column}, unit m assumed (else mm, cm or normalized + scale); "
                        "`tacdata phases` segments by it"
                    )
                    return {"stream": s, "column": column, "unit": "m"}
        self.notes.append("no gripper width column found: add `gripper` for `tacdata phases`")
        return None

    def _views(self) -> dict[str, Any]:
        views: dict[str, Any] = {}
        for s, spec in self.streams.items():
            if spec["kind"] == "table":
                continue
            tactile = spec["kind"] == "tactile"
            view = s if not tactile or "tactile" in s else f"{s}_tactile"
            views[view] = {"stream": s, "kind": "tactile" if tactile else "visual"}
        return views


def _columns_of(stream: str, columns: list[str]) -> dict[str, Any]:
    """A feature of ``columns`` of ``stream``, each value named by its joint (``position/j1``: ``j1``).

    Where those names repeat (a pose's ``position/x`` and ``orientation/x``) the whole column
    names them (``position_x``).
    """
    names = [_name(c.split("/", 1)[-1]) for c in columns]
    if len(set(names)) < len(names):
        names = [_name(c) for c in columns]
    pairs = zip(columns, names, strict=True)
    return {"stream": stream, "columns": [{"column": c, "name": n} for c, n in pairs]}


def _field_columns(columns: list[str], field: str) -> list[str]:
    return [c for c in columns if c.startswith(f"{field}/")]


def _stream_name(topic: str) -> str:
    parts = [p for p in topic.strip("/").split("/") if p]
    kept = [p for p in parts if p.lower() not in _GENERIC_PARTS] or parts or ["stream"]
    return _name("_".join(kept))


def _name(text: str) -> str:
    """A schema / stream name of the characters LeRobot accepts (lower case, ``_`` for the rest)."""
    name = re.sub(r"[^a-z0-9_]+", "_", text.lower()).strip("_")
    return name or "stream"
