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
