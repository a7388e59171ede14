# Builds the rcp_msgs interface package in a ROS 2 workspace (colcon), so that ROS 2 tools can
# echo, record and call the project's own types. The Rust crate in the same directory does not
# use this file; it embeds the same .msg/.srv/.action files.
cmake_minimum_required(VERSION 3.8)
project(rcp_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RcpLine.msg"
  "msg/ObjectDetection.msg"
  "msg/ObjectDetections.msg"
  "msg/TrajectoryStatus.msg"
  "msg/Notification.msg"
  "msg/LinkState.msg"
  "msg/Heartbeat.msg"
  "msg/HeldObjects.msg"
  "srv/ListGrabStrategies.srv"
  "srv/ListDropStrategies.srv"
  "action/Walk.action"
  "action/Turn.action"
  "action/GoTo.action"
  "action/Grab.action"
  "action/Drop.action"
  "action/MoveHead.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs trajectory_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
