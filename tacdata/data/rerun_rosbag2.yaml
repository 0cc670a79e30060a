# A real `ros2 bag record` MCAP (rerun's test asset rosbag2_2025_09_10-13_03_56_0.mcap): synthetic
# publishers of sensor_msgs/Image (rgb8 640x480), CompressedImage (JPEG) and JointState (~10 Hz).
# Written from `tacdata inspect`: the image header stamps are ~1.2 s older than their log times
# (the publisher reuses a stamp), so the images and every topic not listed (/joy) are timed by
# log time; joint states by header.
# One Image and one CompressedImage in the whole recording: they are held over every tick.
name: rerun_rosbag2
description: rerun's rosbag2 test recording (synthetic publishers), one episode.
robot_type: unknown
fps: 10

source:
  layout: mcap
  options:
    time_source: log        # the synthetic publishers reuse a stamp (/joy too); joint states: header

task:
  fixed: rerun rosbag2 test recording

clock:
  stream: joint_state

alignment:
  tolerance_s: 0.08         # the JPEG is logged 55 ms before the first joint state
  max_hold: 15
  index_fallback: false

streams:
  joint_state:
    kind: table
    key: /joint_state
    time_source: header
    units: {position/shoulder_joint: rad, position/elbow_joint: rad, position/wrist_joint: rad,
            position/gripper_joint: m}
  image:
    kind: camera
    key: /image
    time_source: log
  compressed_image:
    kind: camera
    key: /compressed_image
    time_source: log

features:
  observation.state:
    stream: joint_state
    columns:
      - {column: position/shoulder_joint, name: shoulder_joint}
      - {column: position/elbow_joint, name: elbow_joint}
      - {column: position/wrist_joint, name: wrist_joint}
      - {column: position/gripper_joint, name: gripper_joint}
  observation.velocity:
    stream: joint_state
    columns: [velocity/shoulder_joint, velocity/elbow_joint, velocity/wrist_joint, velocity/gripper_joint]
  action:
    shift: {of: observation.state, steps: 1}

gripper:
  stream: joint_state
  column: position/gripper_joint
  unit: m

views:
  image: {stream: image, kind: visual}
  compressed_image: {stream: compressed_image, kind: visual}

canvas:
  feature: observation.images.canvas
  view_size: 256
  visual: [image, compressed_image]
  tactile: []
