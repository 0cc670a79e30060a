"""The same synthetic session as folder, MCAP and bags reads back identically through tacdata.sources."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tacdata.sources import open_episodes
from tacdata.sources.base import StreamKind
from tacdata.sources.messages import MessageEpisode
from tacdata.synth.export_common import LOG_LATENCY_NS, PUBLISH_LATENCY_NS
from tests.sources.conftest import FORMATS

JOINTS = [f"j{i}" for i in range(1, 8)] + ["gripper"]
#: Cameras written as JPEG in ``mixed`` mode; every other camera must be pixel-identical.
JPEG_CAMERAS = {"left_wrist_view"}


def _folder(session: Path) -> dict:
    return {ep.episode_id: ep for ep in open_episodes(session)}


def _assert_tables_equal(folder, ep: MessageEpisode) -> None:
    joints = folder.read_table("observation.state.joint_position")
    js = ep.read_table("/joint_states")
    assert np.array_equal(js.time_ns, joints.time_ns)
    assert np.array_equal(js.matrix([f"position/{j}" for j in JOINTS]), joints.matrix(JOINTS))
    assert list(ep.read_table("/joint_states", field="position").columns) == JOINTS
    for name, topic in (
        ("observation.state.eef_pose", "/eef_pose"),
        ("actions.eef_pose", "/actions/eef_pose"),
    ):
        a, b = folder.read_table(name), ep.read_table(topic)
        assert np.array_equal(b.time_ns, a.time_ns)
        assert np.array_equal(b.matrix(list(b.columns)), a.matrix(list(a.columns)))
    assert np.array_equal(ep.read_table("/gripper/width").columns["data"], joints.columns["gripper"])
    assert ep.metadata()["language_instruction"] == folder.metadata()["language_instruction"]


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_same_data_in_every_format(fmt: str, synth_session: Path, export: Callable[..., Path]) -> None:
    folder = _folder(synth_session)
    episodes = list(open_episodes(export(fmt)))
    assert [ep.episode_id for ep in episodes] == sorted(folder)
    for k, ep in enumerate(episodes):
        ref = folder[ep.episode_id]
        _assert_tables_equal(ref, ep)
        cameras = [s for s in ref.streams() if s.kind is not StreamKind.TABLE]
        kinds = {s.name: s.kind for s in ep.streams()}
        for cam in cameras:
            topic = f"/cameras/{cam.name}"
            assert kinds[topic] is cam.kind
            assert np.array_equal(ep.frame_times_ns(topic), ref.frame_times_ns(cam.name))
            if k:  # pixels of the first episode only: decoding is the slow part
                continue
            packets = FORMATS[fmt][1].get("images", "mixed") == "packets"
            jpeg = cam.name in JPEG_CAMERAS and not packets
            for a, b in zip(ref.iter_frames(cam.name), ep.iter_frames(topic), strict=True):
                diff = np.abs(a.image.astype(np.int16) - b.image.astype(np.int16))
                if jpeg:
                    assert diff.mean() < 3.0, (topic, a.index)
                else:
                    assert not diff.any(), (topic, a.index)
                    if cam.kind is StreamKind.TACTILE or packets:
                        assert a.keyframe == b.keyframe, (topic, a.index)


def test_packets_are_the_source_bitstream(synth_session: Path, export: Callable[..., Path]) -> None:
    """H.265 tactile packets keep the recorded keyframes; their frames decode like the MP4's."""
    folder = _folder(synth_session)
    ep = next(iter(open_episodes(export("mcap_protobuf"))))
    ref = folder[ep.episode_id]
    for name in ("left_wrist_left_tactile", "third_view"):
        packets = list(ep.iter_packets(f"/cameras/{name}"))
        keys = [f.keyframe for f in ref.iter_frames(name)]
        assert [p.keyframe for p in packets] == keys
        assert packets[0].codec == ("hevc" if "tactile" in name else "h264")
        assert [p.time_ns for p in packets] == ref.frame_times_ns(name).tolist()


@pytest.mark.parametrize(
    ("fmt", "marker"), [("mcap_ros2", "bool"), ("bag1", "string"), ("bag2_mcap", "bool")]
)
def test_one_recording_split_at_markers(
    fmt: str, marker: str, synth_session: Path, export: Callable[..., Path]
) -> None:
    folder = _folder(synth_session)
    root = export(fmt, split=True, marker=marker)
    episodes = list(open_episodes(root, {"episode_marker": "/episode"}))
    assert [ep.episode_id for ep in episodes] == ["session/episode_0000", "session/episode_0001"]
    for ep, ref_id in zip(episodes, sorted(folder), strict=True):
        _assert_tables_equal(folder[ref_id], ep)
        assert np.array_equal(
            ep.frame_times_ns("/cameras/left_wrist_left_tactile"),
            folder[ref_id].frame_times_ns("left_wrist_left_tactile"),
        )
    # without the marker option the recording is one episode holding both
    (whole,) = open_episodes(root)
    assert len(whole.read_table("/joint_states")) == sum(
        len(f.read_table("observation.state.joint_position")) for f in folder.values()
    )


@pytest.mark.parametrize(("fmt", "publish"), [("mcap_ros2", PUBLISH_LATENCY_NS), ("bag1", LOG_LATENCY_NS)])
def test_time_sources(fmt: str, publish: int, synth_session: Path, export: Callable[..., Path]) -> None:
    """Header stamps by default; log and publish time per stream (bags: publish = log)."""
    folder = _folder(synth_session)
    topic = "/cameras/third_view"
    stamps = folder[sorted(folder)[0]].frame_times_ns("third_view")
    for source, offset in (("header", 0), ("log", LOG_LATENCY_NS), ("publish", publish)):
        ep = next(iter(open_episodes(export(fmt), {"time_sources": {topic: source}})))
        assert np.array_equal(ep.frame_times_ns(topic) - stamps, np.full(len(stamps), offset)), source
        assert next(iter(ep.iter_frames(topic))).time_ns == stamps[0] + offset


@pytest.mark.parametrize("fmt", ["mcap_ros2", "mcap_protobuf", "bag1", "bag2_sqlite3", "bag2_mcap"])
def test_episodes_pickle_for_worker_processes(fmt: str, export: Callable[..., Path]) -> None:
    """Process pools (ingest --workers, phases) send readers to workers: they must pickle, used or not."""
    import pickle

    ep = next(iter(open_episodes(export(fmt))))
    rows = len(ep.read_table("/joint_states"))
    next(iter(ep.iter_frames("/cameras/left_wrist_left_tactile")))
    clone = pickle.loads(pickle.dumps(ep))
    assert len(clone.read_table("/joint_states")) == rows
    assert np.array_equal(
        clone.frame_times_ns("/cameras/left_wrist_left_tactile"),
        ep.frame_times_ns("/cameras/left_wrist_left_tactile"),
    )


@pytest.mark.parametrize("name", ["left_wrist_left_tactile", "third_view"])
def test_packets_remux_to_mp4_bit_exact(name: str, export: Callable[..., Path], tmp_path: Path) -> None:
    """Copy mode: packets into an MP4 decode to the same frames and keyframes, no re-encode."""
    import av

    from tacdata.sources.messages.remux import write_packets_mp4

    ep = next(iter(open_episodes(export("mcap_ros2" if "tactile" in name else "mcap_protobuf"))))
    topic = f"/cameras/{name}"
    n = write_packets_mp4(
        ep.iter_packets(topic), tmp_path / "copy.mp4", fps=30, frames=len(ep.frame_times_ns(topic))
    )
    with av.open(str(tmp_path / "copy.mp4")) as c:
        decoded = [(f.to_ndarray(format="rgb24"), f.key_frame) for f in c.decode(c.streams.video[0])]
    frames = list(ep.iter_frames(topic))
    assert len(decoded) == len(frames) == n
    for f, (image, key) in zip(frames, decoded, strict=True):
        assert np.array_equal(f.image, image) and f.keyframe == bool(key)
