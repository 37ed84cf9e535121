# rosbag2's player control interfaces, built here because the kilted wheels on PyPI do not ship them.
# The .msg and .srv files are rosbag2's own (ros2/rosbag2, rosbag2_interfaces, Apache-2.0), unchanged, so the
# types and their hashes are those a real install has: `ros2 service call /rosbag2_player/pause ...` works on both.
cmake_minimum_required(VERSION 3.16)
project(rosbag2_interfaces)

find_package(ament_cmake REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ReadSplitEvent.msg"
  "msg/WriteSplitEvent.msg"
  "srv/Burst.srv"
  "srv/GetRate.srv"
  "srv/IsPaused.srv"
  "srv/Pause.srv"
  "srv/Play.srv"
  "srv/PlayNext.srv"
  "srv/Resume.srv"
  "srv/Seek.srv"
  "srv/SetRate.srv"
  "srv/Snapshot.srv"
  "srv/SplitBagfile.srv"
  "srv/Stop.srv"
  "srv/TogglePaused.srv"
  DEPENDENCIES builtin_interfaces
)

include("${CMAKE_CURRENT_LIST_DIR}/../cmake/pypi_wheels.cmake" OPTIONAL)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
