# Flexiv Rizon 4 + two InTac S1 tactile sensors, raw folder layout (docs/design.md).
# Reproduces upstream TacPAC's feature set (observation.state 8, action 8,
# observation.state.eef_pose 10, actions.eef_pose 10) plus the shared visuo-tactile canvas.
name: flexiv_intac
description: Flexiv Rizon 4 arm, Grav gripper, two InTac S1 vision-based tactile sensors.
robot_type: flexiv_rizon4
fps: 30

source:
  layout: folder            # folder | mcap | rosbag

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
    key: observation.state.joint_position
    units: {j1: rad, j2: rad, j3: rad, j4: rad, j5: rad, j6: rad, j7: rad, gripper: m}
  eef_pose:
    kind: table
    key: observation.state.eef_pose
    units: {x: m, y: m, z: m, gripper: m}
  eef_action:
    kind: table
    key: actions.eef_pose
    units: {tcp.x: m, tcp.y: m, tcp.z: m, gripper.pos: normalized}
  third_view:
    kind: camera
    key: third_view
  second_third_view:
    kind: camera
    key: second_third_view
    optional: true
  left_wrist_view:
    kind: camera
    key: left_wrist_view
  left_wrist_left_tactile:
    kind: tactile
    key: left_wrist_left_tactile
  left_wrist_right_tactile:
    kind: tactile
    key: left_wrist_right_tactile

features:
  observation.state:
    stream: joint_position
    columns: [j1, j2, j3, j4, j5, j6, j7, gripper]
  observation.state.eef_pose:
    stream: eef_pose
    columns: [x, y, z, r1, r2, r3, r4, r5, r6, gripper]
  actions.eef_pose:
    stream: eef_action
    columns:
      [tcp.x, tcp.y, tcp.z, tcp.r1, tcp.r2, tcp.r3, tcp.r4, tcp.r5, tcp.r6,
       {column: gripper.pos, name: gripper, scale: 0.1, unit: m}]   # upstream: gripper.pos * 0.1
  action:
    shift: {of: observation.state, steps: 1}   # upstream: action[t] = state[t+1], tail padded

gripper:
  stream: joint_position
  column: gripper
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
