# The upstream tf2_msgs messages (ros2/geometry2, Jazzy), which the registries do not carry, so
# /tf and /tf_static interoperate with tf2, RViz and Foxglove: the same definitions give the same
# type hashes (test/test_workspace.py checks them against rosbags' Jazzy typestore). The
# FrameGraph service and LookupTransform action are left out: nothing here serves them.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
