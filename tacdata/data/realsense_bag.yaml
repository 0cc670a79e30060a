# An Intel RealSense recording as a ROS 1 bag (`realsense-viewer` / librealsense's recorder):
# colour (rgb8) and 16-bit depth (mono16, millimetres) on the topics below, no robot, no tables.
# A camera-only rig: the colour stream is the clock, there are no numeric features and no
# canvas, so the dataset holds one video feature per view. Checked on LeRobot's test_rs.bag
# (../shared/external/lerobot/tests-artifacts-cameras/): its header stamps are epoch times but
# its log times start at 0, so streams are timed by log time; its depth frames were logged
# 0.16 s before the first colour frame, hence the wide tolerance and hold.
name: realsense_bag
description: Intel RealSense colour + 16-bit depth (ROS 1 bag), camera only; colour is the clock.
robot_type: intel_realsense
fps: 30

source:
  layout: rosbag

task:
  fixed: realsense recording

clock:
  stream: color

alignment:
  tolerance_s: 0.2
  max_hold: 5
  index_fallback: false

streams:
  color:
    kind: camera
    key: /device_0/sensor_1/Color_0/image/data
    time_source: log
  depth:
    kind: camera
    key: /device_0/sensor_0/Depth_0/image/data
    time_source: log
    depth_max: 4000        # millimetres stored as white: 0-4 m over the 8-bit range

views:
  color: {stream: color, kind: visual}
  depth: {stream: depth, kind: visual, fit: stretch}
