"""``tacdata inspect``: what a recording holds, so a user can write its rig schema.

For every MCAP file and bag under a path: topics, message types, encodings, counts, rates,
time ranges (log time) and gaps, plus what tacdata would make of each topic (camera, tactile or
table stream, frame size, whether messages carry header stamps; for a type it does not know, the
numbers a ``kind: table`` stream of it would read) and every defect found.
Damaged files are reported, not fatal: a truncated MCAP is read up to its cut for the report.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tacdata.errors import SourceError, TacdataError
from tacdata.sources.messages.fields import as_bytes, get, stamp_ns
from tacdata.sources.messages.options import TruncatedPolicy
from tacdata.sources.messages.store import MessageStore
from tacdata.sources.messages.tables import TableBuilder
from tacdata.sources.messages.types import MessageKind, message_kind, stream_kind

__all__ = ["FileReport", "InspectReport", "TopicReport", "format_report", "inspect_path"]


@dataclass
class TopicReport:
    """One topic: counts and timing (seconds from the file's first message), and its stream view."""

    topic: str
    msgtype: str
    encoding: str
    count: int
    first_s: float | None = None
    last_s: float | None = None
    rate_hz: float | None = None
    max_gap_s: float | None = None
    gaps: list[tuple[float, float]] = field(default_factory=list)
    out_of_order: int = 0
    #: camera, tactile, table, text; ``numbers``: a type tacdata does not know, whose numbers
    #: (``columns``) a ``kind: table`` stream reads.
    stream: str | None = None
    detail: str | None = None
    stamp: str | None = None
    problem: str | None = None
    #: Decoded from the first message (with ``decode``): a frame's size and pixel format, a
    #: table's columns, and the header stamp minus the log time (``None``: no header stamp).
    size: tuple[int, int] | None = None
    pixel_format: str | None = None
    columns: list[str] = field(default_factory=list)
    stamp_offset_s: float | None = None


@dataclass
class FileReport:
    """One MCAP file or bag."""

    path: str
    format: str
    facts: dict[str, Any] = field(default_factory=dict)
    message_count: int = 0
    duration_s: float = 0.0
    topics: list[TopicReport] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


@dataclass
class InspectReport:
    """Every recording found under the inspected path."""

    path: str
    files: list[FileReport]

    @property
    def ok(self) -> bool:
        """No file-level error and no readable-type topic that failed to decode."""
        return all(not f.errors and not any(t.problem for t in f.topics) for f in self.files)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``tacdata inspect --json``)."""
        return {"path": self.path, "ok": self.ok, "files": [asdict(f) for f in self.files]}


def inspect_path(
    path: Path,
    *,
    gap_factor: float = 3.0,
    max_gaps: int = 5,
    decode: bool = True,
    msg_paths: Sequence[str] = (),
) -> InspectReport:
    """Inspect an MCAP file, a bag, or a folder of them.

    Args:
        path: File or folder.
        gap_factor: A gap is an interval longer than this many times the topic's median period.
        max_gaps: Longest gaps listed per topic.
        decode: Decode each readable topic's first message (frame size, stamps, defects).
        msg_paths: Folders of ROS message packages for the types a bag does not define (the
            source option ``msg_paths``).

    Raises:
        SourceError: ``path`` does not exist or holds no MCAP file or bag.
    """
    from tacdata.sources.mcap.source import discover_mcap
    from tacdata.sources.rosbag.source import discover_bags

    path = Path(path)
    if not path.exists():
        raise SourceError(f"{path} does not exist; check the path", file=path)
    bags = discover_bags(path)
    inside = {b for b in bags if b.is_dir()}  # an unclosed ROS 2 bag's .mcap files are the bag's
    targets = sorted({*bags, *(m for m in discover_mcap(path) if not set(m.parents) & inside)})
    if not targets:
        raise SourceError(
            f"no MCAP file or ROS bag at {path} (looked for .mcap, .bag, .db3 and metadata.yaml folders)",
            file=path,
        )
    folders = tuple(msg_paths)
    return InspectReport(
        path=str(path),
        files=[
            _inspect_one(t, gap_factor=gap_factor, max_gaps=max_gaps, decode=decode, msg_paths=folders)
            for t in targets
        ],
    )


def _open(target: Path, msg_paths: tuple[str, ...]) -> MessageStore:
    from tacdata.sources.mcap.store import McapStore
    from tacdata.sources.rosbag.store import BagStore, is_bag

    if is_bag(target):
        return BagStore(target, truncated=TruncatedPolicy.RECOVER, msg_paths=msg_paths)
    return McapStore(target, truncated=TruncatedPolicy.RECOVER)


def _inspect_one(
    target: Path, *, gap_factor: float, max_gaps: int, decode: bool, msg_paths: tuple[str, ...]
) -> FileReport:
    fmt = "mcap" if target.suffix == ".mcap" and target.is_file() else "rosbag"
    report = FileReport(path=str(target), format=fmt)
    try:
        store = _open(target, msg_paths)
        report.facts = store.describe()  # type: ignore[attr-defined]
        report.format = str(report.facts.get("format", fmt))
        if report.facts.get("truncated"):
            report.errors.append(
                (
                    "truncated: the file does not end with an MCAP footer (recorder interrupted); "
                    if report.format == "mcap"
                    else f"truncated: the bag was not closed: {report.facts['damage']}; "
                    if report.facts.get("damage")
                    else "truncated: the bag has no index (recorder interrupted); "
                )
                + "counts below are what is readable before the cut"
            )
        topics = store.topics()
        times: dict[str, list[int]] = {t: [] for t in topics}
        firsts: dict[str, Any] = {}
        for raw in store.messages():
            times.setdefault(raw.topic, []).append(raw.log_time_ns)
            if raw.topic not in firsts:
                firsts[raw.topic] = raw
    except TacdataError as exc:
        report.errors.append(exc.message)
        return report
    everything = [t for ts in times.values() for t in ts]
    start = min(everything) if everything else 0
    report.message_count = len(everything)
    report.duration_s = (max(everything) - start) / 1e9 if everything else 0.0
    for name in sorted(times):
        info = topics.get(name)
        topic = _timing(
            name,
            info.msgtype if info else "",
            info.encoding if info else "",
            times[name],
            start=start,
            gap_factor=gap_factor,
            max_gaps=max_gaps,
        )
        if info is not None and info.count is not None and info.count != topic.count:
            topic.problem = f"index says {info.count} messages, {topic.count} read"
        kind = message_kind(topic.msgtype)
        if kind is not None:
            skind = stream_kind(name, kind)
            topic.stream = skind.value if skind is not None else "text"
        if decode and name in firsts:
            _probe(store, firsts[name], kind, topic)
        report.topics.append(topic)
    report.notes = store.notes()
    return report


def _timing(
    name: str, msgtype: str, encoding: str, stamps: list[int], *, start: int, gap_factor: float, max_gaps: int
) -> TopicReport:
    t = np.asarray(stamps, dtype=np.int64)
    report = TopicReport(topic=name, msgtype=msgtype, encoding=encoding, count=int(t.size))
    if not t.size:
        return report
    report.out_of_order = int(np.count_nonzero(np.diff(t) < 0))
    t = np.sort(t)
    report.first_s, report.last_s = (t[0] - start) / 1e9, (t[-1] - start) / 1e9
    if t.size >= 2 and t[-1] > t[0]:
        report.rate_hz = (t.size - 1) / ((t[-1] - t[0]) / 1e9)
        d = np.diff(t)
        report.max_gap_s = float(d.max()) / 1e9
        median = float(np.median(d))
        if t.size >= 3 and median > 0:
            big = np.flatnonzero(d > gap_factor * median)
            big = big[np.argsort(-d[big], kind="stable")][:max_gaps]
            report.gaps = [(float(t[i] - start) / 1e9, float(d[i]) / 1e9) for i in sorted(big)]
    return report


def _probe(store: MessageStore, raw: Any, kind: MessageKind | None, topic: TopicReport) -> None:
    """Decode one message: frame size or columns, stamp presence, or the defect."""
    from tacdata.sources.messages.images import compressed_to_rgb, raw_to_rgb
    from tacdata.sources.messages.video import codec_of, is_keyframe

    try:
        msg = store.decode(raw)
        if kind is None:
            _probe_numbers(msg, topic)
            return
        stamp = stamp_ns(msg)
        if stamp:
            topic.stamp_offset_s = (stamp - raw.log_time_ns) / 1e9
        if kind.is_video or kind in (MessageKind.JOINT_STATE, MessageKind.VECTOR):
            topic.stamp = (
                f"header ({(stamp - raw.log_time_ns) / 1e6:+.1f} ms from log time)"
                if stamp
                else "none (log time)"
            )
        if kind is MessageKind.IMAGE:
            h, w = raw_to_rgb(msg, depth_max=65535).shape[:2]  # only the size is reported
            topic.size, topic.pixel_format = (w, h), str(get(msg, "encoding", ""))
            topic.detail = f"{w}x{h} {topic.pixel_format}"
        elif kind is MessageKind.COMPRESSED_IMAGE:
            h, w = compressed_to_rgb(msg, depth_max=65535).shape[:2]  # only the size is reported
            topic.size, topic.pixel_format = (w, h), str(get(msg, "format", ""))
            topic.detail = f"{w}x{h} {topic.pixel_format}"
        elif kind is MessageKind.COMPRESSED_VIDEO:
            codec = codec_of(str(get(msg, "format", "")))
            key = is_keyframe(bytes(as_bytes(get(msg, "data", b""))), codec)
            topic.detail = f"{codec} packets, first {'is' if key else 'is not'} a keyframe"
        elif kind.is_table:
            builder = TableBuilder(kind, topic.msgtype)
            builder.add(msg, raw.log_time_ns)
            table, _ = builder.build(topic.topic, store.path)
            topic.columns = list(table.columns)
            topic.detail = _preview(topic.columns)
    except TacdataError as exc:
        topic.problem = exc.message


def _probe_numbers(msg: Any, topic: TopicReport) -> None:
    """A type tacdata does not know: the numbers a ``kind: table`` stream of it would read."""
    from tacdata.sources.messages.fields import NumericLayout

    try:
        names = NumericLayout.of(msg).columns
    except ValueError:  # a payload (too many numbers): not a table
        return
    if names:
        topic.stream, topic.columns = "numbers", names
        topic.detail = f"{_preview(names)} (declare it a `kind: table` stream to read them)"


def _preview(columns: list[str]) -> str:
    """The first columns of a table, and how many there are when not all are shown."""
    return ", ".join(columns[:6]) + (f", ... ({len(columns)} columns)" if len(columns) > 6 else "")


def format_report(report: InspectReport) -> str:
    """The report as text for a terminal."""
    lines: list[str] = []
    for f in report.files:
        facts = ", ".join(
            f"{k} {v}" for k, v in f.facts.items() if k not in ("format", "files") and v not in (None, "")
        )
        lines.append(f"{f.path}")
        lines.append(
            f"  {f.format}: {f.message_count} messages over {f.duration_s:.3f} s"
            + (f"; {facts}" if facts else "")
        )
        if f.topics:
            width = max(len(t.topic) for t in f.topics)
            twidth = max(len(t.msgtype) for t in f.topics)
            ewidth = max(len("encoding"), *(len(t.encoding or "-") for t in f.topics))
            lines.append(
                f"  {'topic':<{width}}  {'type':<{twidth}}  {'encoding':<{ewidth}}  {'count':>6}  "
                f"{'rate Hz':>8}  {'first s':>8}  {'last s':>8}  {'max gap s':>9}  stream"
            )
            for t in f.topics:
                stream = " ".join(x for x in (t.stream, t.detail) if x) or "-"
                lines.append(
                    f"  {t.topic:<{width}}  {t.msgtype:<{twidth}}  {t.encoding or '-':<{ewidth}}  "
                    f"{t.count:>6}  {_num(t.rate_hz, 2):>8}  {_num(t.first_s, 3):>8}  "
                    f"{_num(t.last_s, 3):>8}  {_num(t.max_gap_s, 3):>9}  {stream}"
                )
        for t in f.topics:
            if t.stamp:
                lines.append(f"  stamps {t.topic}: {t.stamp}")
            if t.gaps:
                gaps = ", ".join(f"{length:.3f} s at {at:.3f} s" for at, length in t.gaps)
                lines.append(f"  gaps {t.topic}: {gaps}")
            if t.out_of_order:
                lines.append(
                    f"  out of order {t.topic}: {t.out_of_order} messages logged before their predecessor"
                )
            if t.problem:
                lines.append(f"  PROBLEM {t.topic}: {t.problem}")
        lines.extend(f"  note: {n}" for n in f.notes)
        lines.extend(f"  ERROR: {e}" for e in f.errors)
    return "\n".join(lines)


def _num(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"
