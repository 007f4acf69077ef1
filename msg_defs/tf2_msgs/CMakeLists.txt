cmake_minimum_required(VERSION 3.16)
# tf2_msgs/msg/TFMessage, the message of /tf and /tf_static, is not among the Jazzy PyPI wheels: this is
# its public one-line definition, built the way strainbeam_msgs is (same name, same definition, so the
# same type hash as the upstream package: RViz, Foxglove and rosbag2 readers take it as theirs).
project(tf2_msgs C CXX)

if(NOT CMAKE_C_STANDARD)
  set(CMAKE_C_STANDARD 99)
endif()
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

include("${CMAKE_CURRENT_SOURCE_DIR}/../cmake/wheel_include_dirs.cmake")
strainbeam_filter_bogus_include_dirs()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)
strainbeam_filter_bogus_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
