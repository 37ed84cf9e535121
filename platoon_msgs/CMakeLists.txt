cmake_minimum_required(VERSION 3.16)
project(platoon_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VehicleState.msg"
  "msg/Disturbance.msg"
  "msg/PlatoonConfig.msg"
  "msg/RejectedMessage.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

# The ROS 2 wheels on PyPI need a fix-up of their exported targets (nothing on a regular install).
include("${CMAKE_CURRENT_LIST_DIR}/../cmake/pypi_wheels.cmake" OPTIONAL)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
