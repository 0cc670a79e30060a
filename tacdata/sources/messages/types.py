"""Which message types tacdata reads, and what each becomes (video frames or table rows).

Type names differ by ecosystem: ``sensor_msgs/msg/Image`` (ROS 2), ``sensor_msgs/Image`` (ROS 1),
``foxglove.CompressedVideo`` (protobuf), ``foxglove_msgs/msg/CompressedVideo`` (ROS). They are
normalised to ``package/Name`` before lookup.
"""

from __future__ import annotations

import enum

from tacdata.sources.base import StreamKind

__all__ = [
    "SUPPORTED",
    "VECTOR_TYPES",
    "MessageKind",
    "message_kind",
    "normalize_type",
    "stream_kind",
    "supported_types",
]

#: The supported types in one line, for error messages.
SUPPORTED = (
    "sensor_msgs/Image, sensor_msgs/CompressedImage, sensor_msgs/JointState, foxglove "
    "CompressedVideo/RawImage/CompressedImage, std_msgs Float32/Float64/Int*/UInt*/Bool, "
    "std_msgs *MultiArray, std_msgs/String, trajectory_msgs/JointTrajectory, sensor_msgs/Joy, "
    "geometry_msgs Pose/Twist/Wrench/Accel/Vector3/Point/"
    "Quaternion (plain or Stamped) and TransformStamped, foxglove PoseInFrame; any other type "
    "as a table of its numbers (declare the topic as a `kind: table` stream)"
)


class MessageKind(enum.Enum):
    """What a message type carries, as far as tacdata is concerned."""

    IMAGE = "image"
    COMPRESSED_IMAGE = "compressed_image"
    COMPRESSED_VIDEO = "compressed_video"
    JOINT_STATE = "joint_state"
    SCALAR = "scalar"
    ARRAY = "array"
    VECTOR = "vector"  # fixed named numeric fields: poses, twists, wrenches (tables.VECTOR_FIELDS)
    FIELDS = "fields"  # any other type a schema reads as a table: its numbers by field path
    TEXT = "text"

    @property
    def is_video(self) -> bool:
        """Whether messages of this kind are frames of a video stream."""
        return self in (MessageKind.IMAGE, MessageKind.COMPRESSED_IMAGE, MessageKind.COMPRESSED_VIDEO)

    @property
    def is_table(self) -> bool:
        """Whether messages of this kind are rows of a numeric table."""
        return self in (
            MessageKind.JOINT_STATE,
            MessageKind.SCALAR,
            MessageKind.ARRAY,
            MessageKind.VECTOR,
            MessageKind.FIELDS,
        )


#: geometry_msgs types read as fixed numeric columns; the columns are in tables.VECTOR_FIELDS.
VECTOR_TYPES = (
    *(
        f"geometry_msgs/{name}{stamped}"
        for name in ("Pose", "Twist", "Wrench", "Accel", "Vector3", "Point", "Quaternion")
        for stamped in ("", "Stamped")
    ),
    "geometry_msgs/TransformStamped",
    "foxglove/PoseInFrame",
    "foxglove_msgs/PoseInFrame",
)
_SCALARS = ("Float32", "Float64", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64")
_KINDS: dict[str, MessageKind] = {
    "sensor_msgs/Image": MessageKind.IMAGE,
    "foxglove/RawImage": MessageKind.IMAGE,
    "foxglove_msgs/RawImage": MessageKind.IMAGE,
    "sensor_msgs/CompressedImage": MessageKind.COMPRESSED_IMAGE,
    "foxglove/CompressedImage": MessageKind.COMPRESSED_IMAGE,
    "foxglove_msgs/CompressedImage": MessageKind.COMPRESSED_IMAGE,
    "foxglove/CompressedVideo": MessageKind.COMPRESSED_VIDEO,
    "foxglove_msgs/CompressedVideo": MessageKind.COMPRESSED_VIDEO,
    "sensor_msgs/JointState": MessageKind.JOINT_STATE,
    "trajectory_msgs/JointTrajectory": MessageKind.JOINT_STATE,  # its first point, by joint name
    "sensor_msgs/Joy": MessageKind.ARRAY,  # axes[i], buttons[i]
    "std_msgs/Bool": MessageKind.SCALAR,
    "std_msgs/String": MessageKind.TEXT,
    **{f"std_msgs/{s}": MessageKind.SCALAR for s in _SCALARS},
    **{f"std_msgs/{s}MultiArray": MessageKind.ARRAY for s in _SCALARS},
    **dict.fromkeys(VECTOR_TYPES, MessageKind.VECTOR),
}


def normalize_type(name: str) -> str:
    """Normalise ``sensor_msgs/msg/Image`` and ``sensor_msgs.msg.Image`` to ``sensor_msgs/Image``."""
    name = name.strip().replace(".", "/")
    parts = [p for p in name.split("/") if p]
    if len(parts) == 3 and parts[1] in ("msg", "srv", "action"):
        parts = [parts[0], parts[2]]
    return "/".join(parts)


def message_kind(msgtype: str, *, as_table: bool = False) -> MessageKind | None:
    """The kind of a message type, or ``None`` when tacdata cannot read it.

    ``as_table``: the topic is read as a numeric table (a rig schema's ``kind: table``
    stream), so a type tacdata does not know is read by its numbers (``FIELDS``).
    """
    kind = _KINDS.get(normalize_type(msgtype))
    return MessageKind.FIELDS if kind is None and as_table else kind


def stream_kind(topic: str, kind: MessageKind) -> StreamKind | None:
    """The stream kind of a topic: video topics named ``*tactile*`` are tactile, like folder names."""
    if kind.is_video:
        return StreamKind.TACTILE if "tactile" in topic.lower() else StreamKind.CAMERA
    if kind.is_table:
        return StreamKind.TABLE
    return None


def supported_types() -> list[str]:
    """Every message type tacdata reads (normalised names), sorted."""
    return sorted(_KINDS)
