cmake_minimum_required(VERSION 3.8)
project(bridge_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AnchorageState.msg"
  "msg/TendonCommand.msg"
  "msg/DeckState.msg"
  "msg/WindState.msg"
  "msg/MonitorStatus.msg"
  "msg/TendonLaw.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
