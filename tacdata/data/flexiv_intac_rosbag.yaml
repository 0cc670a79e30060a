# Flexiv Rizon 4 + two InTac S1 tactile sensors recorded as ROS 1 or ROS 2 bags (the topics written by
# tacdata.synth.export_rosbag; `tacdata inspect FILE` lists them). Same features as flexiv_intac.yaml.
# Reproduces upstream TacPAC's feature set (observation.state 8, action 8,
# observation.state.eef_pose 10, actions.eef_pose 10) plus the shared visuo-tactile canvas.
name: flexiv_intac_rosbag
description: Flexiv Rizon 4 arm, Grav gripper, two InTac S1 vision-based tactile sensors. Recorded as ROS 1 / ROS 2 bags.
robot_type: flexiv_rizon4
fps: 30

source:
  layout: rosbag
  # episode_marker: /episode          # set for one recording holding many episodes (std_msgs/Bool or String)
  options:
    metadata_topic: /metadata         # std_msgs/String with the episode's metadata.json as JSON

task:
  metadata_key: language_instruction   # metadata.json key holding the task text
  default: null                        # used when the key is absent (null: absent is an error)

clock:
  stream: joint_position    # control ticks come from this numeric stream's time column

alignment:
  tolerance_s: null         # camera frame to control tick; null = half a control period
  max_hold: 3               # a gap may be filled by holding the previous frame this many ticks
  index_fallback: true      # streams without timestamps align by index (warns on length mismatch)

streams:
  joint_position:
    kind: table
    key: /joint_states                # sensor_msgs/JointState, joints j1..j7 and gripper
    time_source: header
    units: {position/j1: rad, position/j2: rad, position/j3: rad, position/j4: rad, position/j5: rad,
            position/j6: rad, position/j7: rad, position/gripper: m}
  eef_pose:
    kind: table
    key: /eef_pose                    # std_msgs/Float64MultiArray: x y z r1..r6 gripper
    time_source: log                  # no header: the log time is the sample time
  eef_action:
    kind: table
    key: /actions/eef_pose            # std_msgs/Float64MultiArray: tcp.x .. tcp.r6 gripper.pos
    time_source: log
  third_view:
    kind: camera
    key: /cameras/third_view
    time_source: header
  second_third_view:
    kind: camera
    key: /cameras/second_third_view
    time_source: header
    optional: true
  left_wrist_view:
    kind: camera
    key: /cameras/left_wrist_view
    time_source: header
  left_wrist_left_tactile:
    kind: tactile
    key: /cameras/left_wrist_left_tactile
    time_source: header
  left_wrist_right_tactile:
    kind: tactile
    key: /cameras/left_wrist_right_tactile
    time_source: header

features:
  observation.state:
    stream: joint_position
    columns:
      - {column: position/j1, name: j1}
      - {column: position/j2, name: j2}
      - {column: position/j3, name: j3}
      - {column: position/j4, name: j4}
      - {column: position/j5, name: j5}
      - {column: position/j6, name: j6}
      - {column: position/j7, name: j7}
      - {column: position/gripper, name: gripper}
  observation.state.eef_pose:
    stream: eef_pose
    columns:
      - {column: 'data[0]', name: x}
      - {column: 'data[1]', name: y}
      - {column: 'data[2]', name: z}
      - {column: 'data[3]', name: r1}
      - {column: 'data[4]', name: r2}
      - {column: 'data[5]', name: r3}
      - {column: 'data[6]', name: r4}
      - {column: 'data[7]', name: r5}
      - {column: 'data[8]', name: r6}
      - {column: 'data[9]', name: gripper}
  actions.eef_pose:
    stream: eef_action
    columns:
      - {column: 'data[0]', name: tcp.x}
      - {column: 'data[1]', name: tcp.y}
      - {column: 'data[2]', name: tcp.z}
      - {column: 'data[3]', name: tcp.r1}
      - {column: 'data[4]', name: tcp.r2}
      - {column: 'data[5]', name: tcp.r3}
      - {column: 'data[6]', name: tcp.r4}
      - {column: 'data[7]', name: tcp.r5}
      - {column: 'data[8]', name: tcp.r6}
      - {column: 'data[9]', name: gripper, scale: 0.1, unit: m}   # upstream: gripper.pos * 0.1
  action:
    shift: {of: observation.state, steps: 1}   # upstream: action[t] = state[t+1], tail padded

gripper:
  stream: joint_position
  column: position/gripper
  unit: m

views:
  third_view: {stream: third_view, kind: visual}
  left_wrist_view: {stream: left_wrist_view, kind: visual}
  left_wrist_left_tactile: {stream: left_wrist_left_tactile, kind: tactile}
  left_wrist_right_tactile: {stream: left_wrist_right_tactile, kind: tactile}

canvas:
  feature: observation.images.canvas
  view_size: 256
  tactile_size: 128
  visual: [third_view, left_wrist_view]
  tactile: [left_wrist_left_tactile, left_wrist_right_tactile]
