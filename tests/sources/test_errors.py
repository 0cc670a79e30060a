"""Damaged and odd recordings: clear errors or documented recovery, never a silently partial episode."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tacdata.errors import DecodeError, SourceError
from tacdata.sources import open_episodes
from tacdata.sources.mcap import McapStore
from tacdata.sources.messages import MessageEpisode, SourceOptions
from tacdata.synth.export_common import Outgoing, marker_message
from tacdata.synth.export_mcap import write_mcap

TACTILE = "/cameras/left_wrist_left_tactile"


def _first_mcap(root: Path) -> Path:
    return sorted(root.rglob("*.mcap"))[0]


def _packets(export: Callable[..., Path], n: int = 40) -> list[Outgoing]:
    ep = next(iter(open_episodes(_first_mcap(export("mcap_protobuf")))))
    out = []
    for p in ep.iter_packets(TACTILE):
        if p.index >= n:
            break
        out.append(Outgoing(p.time_ns, TACTILE, "video", p.time_ns, {"data": p.data, "format": "h265"}))
    return out


def _episode(path: Path, **options: object) -> MessageEpisode:
    (ep,) = open_episodes(path, options or None)
    assert isinstance(ep, MessageEpisode)
    return ep


def test_truncated_mcap_is_refused_or_recovered(synth_session: Path, tmp_path: Path) -> None:
    from tacdata.synth.export_mcap import export_mcap

    export_mcap(
        synth_session, tmp_path / "small chunks", encoding="protobuf", images="packets", chunk_size=32_768
    )
    src = _first_mcap(tmp_path / "small chunks")
    data = src.read_bytes()
    cut = int(np.random.default_rng(4).integers(len(data) // 3, len(data) - 100))
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[:cut])
    with pytest.raises(SourceError, match=rf"file {bad}: MCAP file is truncated: its {cut} bytes do not end"):
        list(open_episodes(bad))
    with pytest.raises(SourceError, match=r"set the source option truncated: recover"):
        McapStore(bad)
    full = _episode(src).read_table("/joint_states")
    recovered = _episode(bad, truncated="recover")
    rows = recovered.read_table("/joint_states")
    assert 0 < len(rows) < len(full)
    assert np.array_equal(rows.time_ns, full.time_ns[: len(rows)])
    assert any("truncated file" in n for n in recovered.notes())


def test_not_an_mcap_file(tmp_path: Path) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_bytes(b"hello world, not an mcap file")
    with pytest.raises(
        SourceError, match=r"not an MCAP file \(starts with b'hello wo', expected the MCAP magic\)"
    ):
        McapStore(bad)


def test_corrupt_chunk_is_an_error(export: Callable[..., Path], tmp_path: Path) -> None:
    src = _first_mcap(export("mcap_ros2"))
    data = bytearray(src.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    ep = _episode(bad)
    with pytest.raises(SourceError, match=r"MCAP chunk at byte [0-9]+ is corrupt \((CRC mismatch|.*Error)"):
        for topic in ("/joint_states", "/cameras/third_view", TACTILE):
            list(ep.frame_times_ns(topic)) if topic != "/joint_states" else ep.read_table(topic)


@pytest.mark.parametrize("index", [0, 17])
def test_corrupt_h265_packet(index: int, export: Callable[..., Path], tmp_path: Path) -> None:
    packets = _packets(export)
    broken = bytearray(packets[index].fields["data"])
    broken[6:] = np.random.default_rng(index).integers(0, 256, len(broken) - 6, dtype=np.uint8).tobytes()
    packets[index] = Outgoing(
        packets[index].log_ns,
        TACTILE,
        "video",
        packets[index].stamp_ns,
        {"data": bytes(broken), "format": "h265"},
    )
    path = write_mcap(tmp_path / "corrupt.mcap", packets, encoding="protobuf")
    ep = _episode(path)
    assert len(ep.frame_times_ns(TACTILE)) == len(packets)  # timestamps alone are fine
    t = (packets[index].stamp_ns - packets[0].log_ns) / 1e9
    with pytest.raises(
        DecodeError, match=rf"stream {TACTILE}, .*t={t:.3f}s: hevc packets? {index}\b.* produced no frame"
    ):
        list(ep.iter_frames(TACTILE))


def test_video_frames_out_of_order(export: Callable[..., Path], tmp_path: Path) -> None:
    packets = _packets(export, n=10)
    a, b = packets[4], packets[5]
    packets[4] = Outgoing(a.log_ns, TACTILE, "video", b.stamp_ns, a.fields)
    packets[5] = Outgoing(b.log_ns, TACTILE, "video", a.stamp_ns, b.fields)
    ep = _episode(write_mcap(tmp_path / "swapped.mcap", packets, encoding="protobuf"))
    with pytest.raises(
        SourceError, match=r"frame 5 is stamped [0-9.]+ ms before frame 4: messages out of time order"
    ):
        ep.frame_times_ns(TACTILE)
    with pytest.raises(SourceError, match=r"frame 5 is stamped"):
        list(ep.iter_frames(TACTILE))
    # by log time the stream is in order: the documented way out
    assert len(_episode(tmp_path / "swapped.mcap", time_source="log").frame_times_ns(TACTILE)) == 10


def test_table_rows_out_of_order_are_sorted(tmp_path: Path) -> None:
    stamps = [30, 10, 20]
    rows = [
        Outgoing(100 + i, "/js", "joints", s, {"names": ["a"], "position": np.array([float(s)])})
        for i, s in enumerate(stamps)
    ]
    ep = _episode(write_mcap(tmp_path / "rows.mcap", rows))
    table = ep.read_table("/js")
    assert table.time_ns.tolist() == [10, 20, 30]
    assert table.columns["position/a"].tolist() == [10.0, 20.0, 30.0]
    assert ep.notes() == ["/js: 1 rows out of time order, sorted by time"]


def test_missing_and_unsupported_topics(export: Callable[..., Path], tmp_path: Path) -> None:
    (ep, *_) = open_episodes(export("bag1"))
    with pytest.raises(
        SourceError, match=r"missing topic '/wrist/force'; nearest topics present: '/.*' \(of 10\)$"
    ):
        ep.read_table("/wrist/force")
    with pytest.raises(
        SourceError, match=r"topic '/cameras/third_view' \(sensor_msgs/msg/Image\) is not numeric"
    ):
        ep.read_table("/cameras/third_view")
    with pytest.raises(
        SourceError, match=r"'/metadata' \(std_msgs/msg/String\) is not numeric; use it as episode"
    ):
        ep.read_table("/metadata")
    path = tmp_path / "odd.mcap"
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema("my_msgs/Wrench", "jsonschema", b"{}")
        ch = w.register_channel("/wrench", "json", schema)
        w.add_message(ch, log_time=1, publish_time=1, data=json.dumps({"force": [1, 2, 3]}).encode())
        raw = w.register_channel("/blob", "cbor", 0)
        w.add_message(raw, log_time=2, publish_time=2, data=b"\x01")
        w.finish()
    odd = _episode(path)
    assert odd.streams() == []
    with pytest.raises(
        SourceError, match=r"topic '/wrench' has message type 'my_msgs/Wrench', which tacdata cannot"
    ):
        odd.read_table("/wrench")
    store = McapStore(path)
    blob = next(iter(store.messages(["/blob"])))
    with pytest.raises(DecodeError, match=r"stream /blob, .*no decoder for message encoding 'cbor'"):
        store.decode(blob)


def test_markers(tmp_path: Path) -> None:
    def row(t: int) -> Outgoing:
        return Outgoing(t, "/width", "float", t, {"value": float(t)})

    items = [
        marker_message(10, True, "string"),
        row(11),
        row(12),
        marker_message(13, False, "string"),
        row(14),
        marker_message(20, True, "string"),
        row(21),
    ]
    path = write_mcap(tmp_path / "markers.mcap", items)
    first, last = open_episodes(path, {"episode_marker": "/episode"})
    assert first.read_table("/width").columns["data"].tolist() == [11.0, 12.0]
    with pytest.raises(
        SourceError, match=r"recording ends before its stop marker on /episode: the episode is "
    ):
        last.read_table("/width")
    with pytest.raises(
        SourceError, match=r"episode marker topic '/start' is not in the recording; topics: /episode"
    ):
        list(open_episodes(path, {"episode_marker": "/start"}))
    with pytest.raises(
        SourceError, match=r"episode marker must be std_msgs/Bool or std_msgs/String, found std_msgs/"
    ):
        list(open_episodes(path, {"episode_marker": "/width"}))
    bad = write_mcap(tmp_path / "bad.mcap", [Outgoing(5, "/episode", "text", 5, {"text": "go!"})])
    with pytest.raises(SourceError, match=r"marker message 'go!' is neither start nor stop"):
        list(open_episodes(bad, {"episode_marker": "/episode"}))
    assert SourceOptions.from_mapping({"episode_marker": "/episode"}).episode_marker == "/episode"
