"""What the MCAP and bag exporters share: a folder session read back as timed messages.

A session written by :func:`tacdata.synth.record_session` is read back through
``tacdata.sources`` and turned into a format-neutral, time-ordered stream of
:class:`Outgoing` messages; each exporter only serialises them. Topic names are the same in
every format (see :data:`TOPICS`), so one rig schema per layout reads them all.

Video: ``packets`` mode remuxes every camera's MP4 bitstream into Annex B packets (the same
bytes of video as the folder session); ``mixed`` mode writes the RGB cameras as raw ``rgb8``
images (``third_view``, ``second_third_view``) and a JPEG (``left_wrist_view``) and the tactile
sensors as H.265 packets. Clocks: the header stamp is the folder timestamp; stamped messages
are logged :data:`LOG_LATENCY_NS` later (as a real recorder would), unstamped ones at the stamp.
"""

from __future__ import annotations

import heapq
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tacdata.errors import SourceError
from tacdata.sources.base import EpisodeReader, StreamKind

__all__ = [
    "LOG_LATENCY_NS",
    "TOPICS",
    "ImageMode",
    "Outgoing",
    "as_uint8",
    "camera_topic",
    "episode_messages",
    "marker_message",
    "metadata_message",
    "session_episodes",
    "write_session",
]

ImageMode = Literal["mixed", "packets"]

#: Log time minus header stamp of stamped messages, in nanoseconds.
LOG_LATENCY_NS = 5_000_000
#: Publish time minus header stamp (MCAP only), in nanoseconds.
PUBLISH_LATENCY_NS = 2_000_000

#: Folder stream -> topic. Cameras become ``/cameras/<name>``.
TOPICS: dict[str, str] = {
    "observation.state.joint_position": "/joint_states",
    "observation.state.eef_pose": "/eef_pose",
    "actions.eef_pose": "/actions/eef_pose",
    "gripper": "/gripper/width",
    "metadata": "/metadata",
    "marker": "/episode",
}
_JOINT_COLUMNS = [f"j{i}" for i in range(1, 8)] + ["gripper"]
_RAW_CAMERAS = ("third_view", "second_third_view")
_JPEG_CAMERAS = ("left_wrist_view",)


def camera_topic(name: str) -> str:
    """Topic of a folder camera stream."""
    return f"/cameras/{name}"


@dataclass(frozen=True, order=True)
class Outgoing:
    """One message to write, format-neutral.

    Attributes:
        log_ns: Log (record) time in nanoseconds; messages are yielded in this order.
        topic: Topic name.
        kind: ``image`` (``rgb``), ``jpeg`` (``jpeg``), ``video`` (``data``, ``format``),
            ``joints`` (``names``, ``position``), ``array`` (``values``), ``float`` (``value``),
            ``text`` (``text``) or ``bool`` (``flag``).
        stamp_ns: Header stamp in nanoseconds (the sample time).
        fields: Payload, per ``kind``.
    """

    log_ns: int
    topic: str = field(compare=False)
    kind: str = field(compare=False)
    stamp_ns: int = field(compare=False)
    fields: dict[str, Any] = field(compare=False, default_factory=dict)

    @property
    def publish_ns(self) -> int:
        """Publish time: between stamp and log time for stamped messages."""
        return self.stamp_ns + PUBLISH_LATENCY_NS if self.log_ns != self.stamp_ns else self.log_ns


def session_episodes(root: Path) -> list[EpisodeReader]:
    """The episodes of a folder session, through ``tacdata.sources``."""
    from tacdata.sources.folder.reader import FolderEpisode, discover_episodes

    episodes: list[EpisodeReader] = [FolderEpisode(p, root=root) for p in discover_episodes(root)]
    if not episodes:
        raise SourceError(f"no episodes under {root}; record one with `tacdata synth`", file=root)
    return episodes


def episode_messages(episode: EpisodeReader, *, images: ImageMode = "mixed") -> Iterator[Outgoing]:
    """Every message of one folder episode, in log-time order (streams merged lazily)."""
    streams: list[Iterator[Outgoing]] = [iter(_table_messages(episode))]
    for info in episode.streams():
        if info.kind is StreamKind.TABLE:
            continue
        mode = (
            "packets"
            if images == "packets" or info.kind is StreamKind.TACTILE
            else ("jpeg" if info.name in _JPEG_CAMERAS else "image")
        )
        if mode == "image" and info.name not in _RAW_CAMERAS:
            mode = "jpeg"
        streams.append(_camera_messages(episode, info.name, info.path, mode))
    yield from heapq.merge(*streams)


def metadata_message(episode: EpisodeReader, at_ns: int) -> Outgoing:
    """The episode's ``metadata.json`` as a JSON ``std_msgs/String`` logged at ``at_ns``."""
    text = json.dumps(episode.metadata(), sort_keys=True)
    return Outgoing(at_ns, TOPICS["metadata"], "text", at_ns, {"text": text})


def marker_message(at_ns: int, start: bool, style: Literal["bool", "string"]) -> Outgoing:
    """An episode marker: ``std_msgs/Bool`` flag or ``std_msgs/String`` start/stop."""
    if style == "bool":
        return Outgoing(at_ns, TOPICS["marker"], "bool", at_ns, {"flag": start})
    return Outgoing(at_ns, TOPICS["marker"], "text", at_ns, {"text": "start" if start else "stop"})


def _with_metadata(episode: EpisodeReader, images: ImageMode) -> Iterator[Outgoing]:
    messages = episode_messages(episode, images=images)
    first = next(messages)
    yield metadata_message(episode, first.log_ns)
    yield first
    yield from messages


def _framed(
    episode: EpisodeReader, images: ImageMode, marker: Literal["bool", "string"]
) -> Iterator[Outgoing]:
    """An episode between start and stop markers (1 ms before the first and after the last message)."""
    messages = episode_messages(episode, images=images)
    first = next(messages)
    start = first.log_ns - 1_000_000
    yield marker_message(start, True, marker)
    yield metadata_message(episode, start)
    yield first
    last = first.log_ns
    for item in messages:
        last = max(last, item.log_ns)
        yield item
    yield marker_message(last + 1_000_000, False, marker)


def write_session(
    session: Path,
    out: Path,
    *,
    suffix: str,
    images: ImageMode,
    split: bool,
    marker: Literal["bool", "string"],
    write: Callable[[Path, Iterator[Outgoing]], object],
) -> list[Path]:
    """Write a folder session through ``write``: one file per episode, or one split recording.

    Per-episode files keep the episode path (``<date>/<operator>/episode_NNNN<suffix>``) and
    start with a metadata message; a split recording (``session<suffix>``) frames every episode
    between start and stop markers.
    """
    episodes = session_episodes(Path(session))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if split:
        target = out / f"session{suffix}"

        def all_messages() -> Iterator[Outgoing]:
            for ep in episodes:
                yield from _framed(ep, images, marker)

        write(target, all_messages())
        return [target]
    written = []
    for ep in episodes:
        target = out / f"{ep.episode_id}{suffix}"
        target.parent.mkdir(parents=True, exist_ok=True)
        write(target, _with_metadata(ep, images))
        written.append(target)
    return written


def _table_messages(episode: EpisodeReader) -> list[Outgoing]:
    out: list[Outgoing] = []
    joints = episode.read_table("observation.state.joint_position")
    times = _times(joints)
    position = joints.matrix(_JOINT_COLUMNS)
    for t, row in zip(times, position, strict=True):
        out.append(
            Outgoing(
                t + LOG_LATENCY_NS,
                TOPICS["observation.state.joint_position"],
                "joints",
                t,
                {"names": _JOINT_COLUMNS, "position": row},
            )
        )
        out.append(Outgoing(t, TOPICS["gripper"], "float", t, {"value": float(row[-1])}))
    for name in ("observation.state.eef_pose", "actions.eef_pose"):
        table = episode.read_table(name)
        values = table.matrix(list(table.columns))
        for t, row in zip(_times(table), values, strict=True):
            out.append(Outgoing(t, TOPICS[name], "array", t, {"values": row}))
    out.sort()
    return out


def _times(table: Any) -> list[int]:
    if table.time_ns is None:
        raise SourceError("table has no time column; the exporters need timestamps", stream=table.name)
    return [int(t) for t in table.time_ns]


def _camera_messages(episode: EpisodeReader, name: str, path: Path, mode: str) -> Iterator[Outgoing]:
    topic = camera_topic(name)
    times = episode.frame_times_ns(name)
    if times is None:
        raise SourceError("camera has no timestamps.csv; the exporters need frame times", stream=name)
    if mode == "packets":
        for index, data, codec in _annexb_packets(path, name):
            t = int(times[index])
            fmt = "h265" if codec == "hevc" else codec
            yield Outgoing(t + LOG_LATENCY_NS, topic, "video", t, {"data": data, "format": fmt})
        return
    import cv2

    for frame in episode.iter_frames(name):
        t = int(times[frame.index])
        if mode == "image":
            yield Outgoing(t + LOG_LATENCY_NS, topic, "image", t, {"rgb": frame.image})
        else:
            ok, jpeg = cv2.imencode(
                ".jpg", cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95]
            )
            if not ok:
                raise SourceError("JPEG encoding failed", stream=name)
            yield Outgoing(t + LOG_LATENCY_NS, topic, "jpeg", t, {"jpeg": jpeg.tobytes()})


def _annexb_packets(path: Path, name: str) -> Iterator[tuple[int, bytes, str]]:
    """``(frame index, Annex B access unit, codec)`` of an MP4 video, in decode order."""
    import av
    from av.bitstream import BitStreamFilterContext

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        codec = stream.codec_context.name
        if codec not in ("h264", "hevc"):
            raise SourceError(f"cannot export {codec} video as packets (h264 or hevc only)", stream=name)
        rate = stream.average_rate or stream.guessed_rate
        tb = stream.time_base
        bsf = BitStreamFilterContext(f"{codec}_mp4toannexb", stream)
        index = 0
        for packet in container.demux(stream):
            for out in bsf.filter(packet if packet.size else None):
                if out.pts is not None and rate and tb:
                    index = round(float(out.pts * tb * rate))
                yield index, bytes(out), codec
                index += 1


def as_uint8(data: bytes) -> np.ndarray:
    """A byte payload as a uint8 array (rosbags' representation of ``uint8[]``)."""
    return np.frombuffer(data, dtype=np.uint8)
