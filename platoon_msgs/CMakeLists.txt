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
  DEPENDENCIES builtin_interfaces std_msgs
)

# The ROS 2 wheels on PyPI export their *__rosidl_generator_py targets with the
# Python include directory of the machine they were built on
# (/opt/python/...), which makes CMake reject them as "non-existent path".
# On a regular ROS 2 install no target matches and this block does nothing.
find_package(Python3 COMPONENTS Interpreter Development NumPy)
get_property(_imported_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported_targets)
  if(_target MATCHES "__rosidl_generator_py$")
    get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_includes)
      list(FILTER _includes EXCLUDE REGEX "^/opt/python/")
      list(APPEND _includes ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_includes}")
    endif()
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
