"""Real third-party recordings of ``../shared/external``: the paths, and a real-image tactile bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

#: ROS 1 bag topics of the tactile bag built from real DIGIT / 9DTact frames.
LEFT, RIGHT, GRIPPER = "/digit/left", "/digit/right", "/gripper/joint_states"
TACTILE_FPS = 30
#: Gripper width (m) per frame: open, a closing, a hold in contact, an opening, open again.
_WIDTH = np.concatenate(
    [np.full(25, 0.08), np.linspace(0.08, 0.04, 10), np.full(40, 0.04), np.linspace(0.04, 0.08, 10),
     np.full(25, 0.08)]
)

TACTILE_SCHEMA = f"""
name: digit_bag
robot_type: gripper
fps: {TACTILE_FPS}
source: {{layout: rosbag}}
task: {{fixed: press the gel}}
clock: {{stream: gripper}}
streams:
  gripper: {{kind: table, key: {GRIPPER}}}
  left: {{kind: tactile, key: {LEFT}}}
  right: {{kind: tactile, key: {RIGHT}}}
features:
  observation.gripper: {{stream: gripper, columns: [position/gripper]}}
gripper: {{stream: gripper, column: position/gripper, unit: m}}
views:
  left_tactile: {{stream: left, kind: tactile}}
  right_tactile: {{stream: right, kind: tactile}}
canvas: {{view_size: 64, tactile_size: 32, tactile: [left_tactile, right_tactile]}}
"""


def recordings(external: Path) -> list[Path]:
    """Every MCAP file, ROS 1 bag and ROS 2 bag (folder, or a lone ``.db3``) under ``external``."""
    out = []
    for p in sorted(external.rglob("*")):
        bag_folder = p.is_dir() and (p / "metadata.yaml").is_file()
        lone_file = p.suffix in (".mcap", ".bag", ".db3") and not (p.parent / "metadata.yaml").is_file()
        if bag_folder or lone_file:
            out.append(p)
    return out


def _frames(external: Path, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    import cv2

    def load(rel: str) -> np.ndarray:
        image = cv2.imread(str(external / rel), cv2.IMREAD_COLOR)
        return cv2.cvtColor(cv2.resize(image, size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)

    return (
        load("tacto/bg_digit_240_320.jpg"),
        load("aurova-grasping-digit/digit_raw.png"),
        load("9dtact/sensor_1/depth_calibration/ref.png"),
        load("9dtact/sensor_1/depth_calibration/sample.png"),
    )


@pytest.fixture(scope="module")
def tactile_bag(external: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A ROS 1 bag of real tactile frames (DIGIT left, 9DTact right) pressed while the gripper holds.

    The contact image fades in over the closing and out over the opening (real sensor frames,
    blended); the gripper width is a JointState. Returns ``(bag, schema.yaml)``.
    """
    from rosbags.rosbag1 import Writer

    from tacdata.sources.rosbag.decoders import standard_typestore

    store = standard_typestore(1)
    t = store.types
    folder = tmp_path_factory.mktemp("tactile bag")
    bag = folder / "press.bag"
    digit_bg, digit_contact, dtact_bg, dtact_contact = _frames(external, (80, 60))
    contact = np.clip((0.08 - _WIDTH) / 0.04, 0.0, 1.0)  # 0 open .. 1 fully closed
    with Writer(bag) as writer:
        conns = {
            LEFT: writer.add_connection(LEFT, "sensor_msgs/msg/Image", typestore=store),
            RIGHT: writer.add_connection(RIGHT, "sensor_msgs/msg/Image", typestore=store),
            GRIPPER: writer.add_connection(GRIPPER, "sensor_msgs/msg/JointState", typestore=store),
        }
        for i, (width, a) in enumerate(zip(_WIDTH, contact, strict=True)):
            ns = 1_000_000_000 + round(i * 1e9 / TACTILE_FPS)
            stamp = t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            header = t["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id="")
            for topic, bg, touch in ((LEFT, digit_bg, digit_contact), (RIGHT, dtact_bg, dtact_contact)):
                image = (bg * (1 - a) + touch * a).astype(np.uint8)
                h, w = image.shape[:2]
                msg = t["sensor_msgs/msg/Image"](
                    header=header, height=h, width=w, encoding="rgb8", is_bigendian=0, step=w * 3,
                    data=image.reshape(-1),
                )
                writer.write(conns[topic], ns + 2_000_000, store.serialize_ros1(msg, "sensor_msgs/msg/Image"))
            joints = t["sensor_msgs/msg/JointState"](
                header=header, name=["gripper"], position=np.array([width]), velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            writer.write(
                conns[GRIPPER], ns + 1_000_000, store.serialize_ros1(joints, "sensor_msgs/msg/JointState")
            )
    schema = folder / "digit_bag.yaml"
    schema.write_text(TACTILE_SCHEMA)
    return bag, schema
