# A joint-only recording: one sensor_msgs/JointState topic in a ROS 1 or ROS 2 bag, no cameras.
# Checked on PlotJuggler's fake_joint_state.bag (../shared/external/plotjuggler/datasamples/):
# six joints published at about 1 kHz, resampled onto a 100 Hz control grid (nearest message
# within half a period). For your robot, change `key` to your topic (often /joint_states) and
# the joint names in the columns (`tacdata inspect BAG` lists them).
name: joint_state_bag
description: Joint positions and velocities of one JointState topic (ROS bag), no cameras; 100 Hz grid.
robot_type: unknown
fps: 100

source:
  layout: rosbag

task:
  fixed: joint state recording

clock:
  rate: 100

streams:
  joints:
    kind: table
    key: /fake_joints_state
    time_source: header
    units: {position/joint_0: rad, position/joint_1: rad, position/joint_2: rad,
            position/joint_3: rad, position/joint_4: rad, position/joint_5: rad}

features:
  observation.state:
    stream: joints
    columns:
      - {column: position/joint_0, name: joint_0}
      - {column: position/joint_1, name: joint_1}
      - {column: position/joint_2, name: joint_2}
      - {column: position/joint_3, name: joint_3}
      - {column: position/joint_4, name: joint_4}
      - {column: position/joint_5, name: joint_5}
  observation.velocity:
    stream: joints
    columns: [velocity/joint_0, velocity/joint_1, velocity/joint_2, velocity/joint_3, velocity/joint_4,
              velocity/joint_5]
  action:
    shift: {of: observation.state, steps: 1}
