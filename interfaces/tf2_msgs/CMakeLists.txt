# tf2_msgs' messages for aco_crawl's pip venv (tools/build_tf2_msgs.sh builds and installs it there).
cmake_minimum_required(VERSION 3.8)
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

# The Jazzy wheels' exported targets (geometry_msgs' Python typesupport and those under it) name the
# Python and NumPy include folders of the machine that built the wheels, which do not exist here, and
# CMake refuses a target with a missing include folder. Those folders are dropped from the imported
# targets: the targets generated here include this Python's and NumPy's (rosidl_generator_py).
get_directory_property(_imported_targets IMPORTED_TARGETS)
foreach(_target IN LISTS _imported_targets)
  get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _includes)
    continue()
  endif()
  set(_kept)
  foreach(_dir IN LISTS _includes)
    if(_dir MATCHES "[$<]" OR EXISTS "${_dir}")
      list(APPEND _kept "${_dir}")
    else()
      message(STATUS "tf2_msgs: dropping the missing include folder ${_dir} of ${_target}")
    endif()
  endforeach()
  set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
endforeach()

ament_package()
