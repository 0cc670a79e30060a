"""Real third-party recordings in ../shared/external: every one inspected, counts right or a precise error."""

from __future__ import annotations

import collections
import json
from pathlib import Path

import numpy as np
import pytest

from tacdata.errors import DecodeError, SourceError
from tacdata.inspect import InspectReport, inspect_path
from tacdata.sources import open_episodes
from tacdata.sources.messages.options import TruncatedPolicy
from tacdata.sources.rosbag import BagStore
from tests.conftest import EXTERNAL

pytestmark = pytest.mark.external

CONFORMANCE = (
    sorted((EXTERNAL / "foxglove-mcap" / "conformance").rglob("*.mcap")) if EXTERNAL.is_dir() else []
)


def _counts(report: InspectReport) -> dict[str, int]:
    (f,) = report.files
    return {t.topic: t.count for t in f.topics if t.count}


@pytest.mark.parametrize("path", CONFORMANCE, ids=[p.stem for p in CONFORMANCE])
def test_mcap_conformance(path: Path, external: Path) -> None:
    """Message counts match the suite's expected records, indexed or not (linear fallback)."""
    expected = json.loads(path.with_suffix(".json").read_text())["records"]
    topics = {dict(r["fields"])["id"]: dict(r["fields"])["topic"] for r in expected if r["type"] == "Channel"}
    want = collections.Counter(
        topics[dict(r["fields"])["channel_id"]] for r in expected if r["type"] == "Message"
    )
    report = inspect_path(path)
    assert not report.files[0].errors
    assert _counts(report) == dict(want)


def test_conformance_suite_is_complete(external: Path) -> None:
    assert len(CONFORMANCE) == 171


#: ROS 1 and ROS 2 bags: relative path -> total messages, or the start of the expected error.
_SERIALIZATION = "cannot open ROS 2 bag (ReaderError: Serialization"
_R2 = "ros2-rosbag2/rosbag2_py/test/resources"
BAGS: dict[str, int | str] = {
    "rosbag.js/fixtures/example.bag": 8647,
    "rosbag.js/fixtures/example-bz2.bag": 8647,
    "rosbag.js/fixtures/example-lz4.bag": 8647,
    "rosbag.js/fixtures/example-unsorted-chunks.bag": 3,
    "rosbag.js/fixtures/no-messages.bag": 0,
    "plotjuggler/datasamples/fake_joint_state.bag": 2725,
    "plotjuggler/datasamples/tilt_laser.bag": 4093,
    "plotjuggler/datasamples/rosbag2_test": 4695,
    "webviz/fixtures/bag-with-empty-message-definition.bag": 14,
    "lerobot/tests-artifacts-cameras/test_rs.bag": 375,
    "foxglove-mcap/testdata/db3/chatter.db3": 7,
    "ros2-rosbag2/ros2bag/test/resources/empty_bag": 0,
    "ros2-rosbag2/rosbag2_py/test/resources/mcap/wbag": 6074,
    "ros2-rosbag2/rosbag2_py/test/resources/sqlite3/wbag": 6074,
    "ros2-rosbag2/rosbag2_py/test/resources/mcap/talker": 20,
    "ros2-rosbag2/rosbag2_py/test/resources/sqlite3/talker": 20,
    "ros2-rosbag2/rosbag2_py/test/resources/mcap/convert_a": 150,
    "ros2-rosbag2/rosbag2_py/test/resources/sqlite3/convert_b": 75,
    "ros2-rosbag2/rosbag2_transport/test/resources/mcap/test_bag_for_seek": 5,
    "ros2-rosbag2/rosbag2_tests/resources/sqlite3/bag_with_topics_and_service_events": 10,
    f"{_R2}/sqlite3/reindex_test_bags/multiple_files/multiple_files_1.db3": 1324,
    "ros2-rosbag2/rosbag2_cpp/test/rosbag2_cpp/bags/topics_and_services.db3": 13,
    "ros2-rosbag2/rosbag2_tests/resources/mcap/wrong_rmw_test": _SERIALIZATION,
    "ros2-rosbag2/rosbag2_tests/resources/sqlite3/wrong_rmw_test": _SERIALIZATION,
}


@pytest.mark.parametrize("rel", sorted(BAGS))
def test_bags_inspected(rel: str, external: Path) -> None:
    report = inspect_path(external / rel)
    (f,) = report.files
    expected = BAGS[rel]
    if isinstance(expected, str):
        assert f.errors and f.errors[0].startswith(expected)
        assert not report.ok
        return
    assert not f.errors
    assert f.message_count == expected
    assert not [t.problem for t in f.topics if t.problem and t.problem.startswith("index says")]


def test_rosbag2_dirs_whose_qos_differ_from_storage(external: Path) -> None:
    """metadata.yaml and storage spell QoS differently here; rosbags alone yields no message."""
    (ep,) = open_episodes(external / "ros2-rosbag2/rosbag2_py/test/resources/sqlite3/talker")
    store = BagStore(ep.root)
    assert sum(1 for m in store.messages(["/topic"])) == 10
    assert store.decode(next(iter(store.messages(["/topic"])))).data == "Hello, world! 0"


def test_empty_message_definition_is_a_precise_error(external: Path) -> None:
    report = inspect_path(external / "webviz/fixtures/bag-with-empty-message-definition.bag")
    (topic,) = report.files[0].topics
    assert topic.problem == (
        "cannot decode led_array_msgs/msg/Status: the bag has no message definition for it and it is "
        "not a standard ROS 1 type; point the source option msg_paths at the folder holding its package "
        "(led_array_msgs/msg/Status.msg)"
    )


def test_a_msg_paths_definition_must_match_the_bags_md5(external: Path, tmp_path: Path) -> None:
    folder = tmp_path / "led_array_msgs" / "msg"
    folder.mkdir(parents=True)
    (folder / "Status.msg").write_text("uint8 state\n")  # not the definition the bag was recorded with
    path = external / "webviz/fixtures/bag-with-empty-message-definition.bag"
    (ep,) = open_episodes(path, {"msg_paths": [str(tmp_path)], "numeric_topics": ["/led_array_status"]})
    with pytest.raises(
        DecodeError, match=r"the definition in .*Status\.msg's md5 \w+ differs from the bag's 53a14e"
    ):
        ep.read_table("/led_array_status")  # type: ignore[attr-defined]


def test_realsense_bag_padding_tolerated(external: Path) -> None:
    """Each Image carries 4 bytes past its definition: read, and the defect named per topic."""
    path = external / "lerobot/tests-artifacts-cameras/test_rs.bag"
    (ep,) = open_episodes(path)
    color = "/device_0/sensor_1/Color_0/image/data"
    depth = "/device_0/sensor_0/Depth_0/image/data"
    frames = list(ep.iter_frames(color))
    assert len(frames) == 5 and frames[0].image.shape == (480, 640, 3)
    with pytest.raises(DecodeError, match=r"frame 0: 16-bit image \(mono16\) needs .*`depth_max`"):
        next(ep.iter_frames(depth))
    (scaled,) = open_episodes(path, {"depth_max": {depth: 4000}})
    depths = [f.image for f in scaled.iter_frames(depth)]
    assert len(depths) == 6 and 0 < int(np.median(depths[0])) < 255  # not the old near-black high byte
    times = ep.frame_times_ns(color)
    assert (
        np.all(np.diff(times) > 0) and times[0] > 1_700_000_000 * 10**9
    )  # header stamps, not 1 ns log times
    assert f"{color}: 4 trailing bytes after each message ignored (not part of its definition)" in ep.notes()
    report = inspect_path(path)
    assert report.ok
    topics = {t.topic: t for t in report.files[0].topics}
    assert topics[color].detail == "640x480 rgb8" and topics[depth].detail == "640x480 mono16"


def test_rosbag2_mcap_from_ros2_bag_record(external: Path) -> None:
    """The real ``ros2 bag record`` file: Image rgb8, CompressedImage JPEG, JointState by name."""
    path = external / "rerun/rosbag2_2025_09_10-13_03_56_0.mcap"
    report = inspect_path(path)
    assert report.ok
    topics = {t.topic: t for t in report.files[0].topics}
    assert topics["/image"].detail == "640x480 rgb8"
    assert topics["/compressed_image"].detail == "640x480 jpeg"
    assert topics["/joint_state"].count == 15 and topics["/joint_state"].stream == "table"
    assert report.files[0].message_count == 194
    (ep,) = open_episodes(path)
    table = ep.read_table("/joint_state", field="position")
    assert list(table.columns) == ["shoulder_joint", "elbow_joint", "wrist_joint", "gripper_joint"]
    assert len(table) == 15 and np.all(np.diff(table.time_ns) > 0)
    (image,) = ep.iter_frames("/image")
    (jpeg,) = ep.iter_frames("/compressed_image")
    assert image.image.shape == jpeg.image.shape == (480, 640, 3)
    assert image.time_ns == ep.frame_times_ns("/image")[0] == 1757502238482648699  # header stamp


def test_json_foxglove_compressed_images(external: Path) -> None:
    (ep,) = open_episodes(external / "lichtblick/e2e-fixtures/custom-camera-model.mcap")
    frames = list(ep.iter_frames("/image/compressed"))
    assert len(frames) == 10 and frames[0].image.shape == (360, 520, 3)


@pytest.mark.parametrize(
    "rel",
    [
        "rerun/foxglove_log.mcap",
        "rerun/simple-protobuf.mcap",
        "rerun/simple_protobuf_vec3.mcap",
        "lichtblick/e2e-fixtures/example_logs.mcap",
    ],
)
def test_other_mcaps_inspected(rel: str, external: Path) -> None:
    report = inspect_path(external / rel)
    assert report.ok and report.files[0].message_count > 0


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_rosbag2_split_bag_without_metadata_yaml(external: Path, storage: str) -> None:
    """rosbag2's own reindex test bag: three split storage files, no ``metadata.yaml`` (never closed)."""
    bag = external / f"ros2-rosbag2/rosbag2_py/test/resources/{storage}/reindex_test_bags/multiple_files"
    with pytest.raises(SourceError, match=r"metadata.yaml is missing.*truncated: recover"):
        list(open_episodes(bag))
    (ep,) = open_episodes(bag, {"truncated": "recover"})
    assert ep.episode_id == "multiple_files" and ep.truncated
    store = BagStore(bag, truncated=TruncatedPolicy.RECOVER)
    assert store.topics()["/chatter"].count == 1324 + 1324 + 529  # every split file, in order
    messages = list(store.messages())
    times = [m.log_time_ns for m in messages]
    assert len(messages) == 3177 and times == sorted(times)
    assert {store.decode(m).data for m in messages[::500]} == {"test"}
    (report,) = inspect_path(bag).files  # inspect reads it too, and says what is wrong
    assert any(
        e.startswith("truncated: the bag was not closed: metadata.yaml is missing") for e in report.errors
    )


def test_types_tacdata_does_not_know_read_as_numbers_from_a_real_bag(external: Path) -> None:
    """plotjuggler's tilt_laser.bag: an Xsens driver's own GPS and thermistor types, and
    sensor_msgs/Imu, read by field path from the bag's embedded definitions."""
    path = external / "plotjuggler/datasamples/tilt_laser.bag"
    (plain,) = open_episodes(path)
    assert "/imu_data" not in {s.name for s in plain.streams()}  # not a stream unless declared
    (ep,) = open_episodes(path, {"numeric_topics": ["/imu_data", "/temperature", "/info_gps"]})
    imu = ep.read_table("/imu_data")
    assert len(imu) == 356 and len(imu.columns) == 37
    assert list(imu.columns)[:4] == ["orientation/x", "orientation/y", "orientation/z", "orientation/w"]
    assert "linear_acceleration/z" in imu.columns and "orientation_covariance[8]" in imu.columns
    assert np.all(np.diff(imu.time_ns) >= 0)
    g = imu.columns["linear_acceleration/z"]
    assert 5.0 < abs(float(np.median(g))) < 15.0  # gravity, in m/s^2
    temperature = ep.read_table("/temperature")
    assert list(temperature.columns) == ["reading", "min_reading", "max_reading"] and len(temperature) == 712
    gps = ep.read_table("/info_gps", field="gps[0]")
    assert list(gps.columns) == ["m_id", "m_navigationStatus", "m_signalQuality", "m_signalStrength"]
