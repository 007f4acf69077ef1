cmake_minimum_required(VERSION 3.16)
# rosidl generates C and C++ type support and a Python C extension.
project(strainbeam_msgs C CXX)

if(NOT CMAKE_C_STANDARD)
  set(CMAKE_C_STANDARD 99)
endif()
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# the PyPI wheels' bogus include paths (see the file)
include("${CMAKE_CURRENT_SOURCE_DIR}/cmake/wheel_include_dirs.cmake")
strainbeam_filter_bogus_include_dirs()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/StrainGauge.msg"
  "msg/StrainGaugeArray.msg"
  "msg/BeamState.msg"
  "msg/AeroState.msg"
  "msg/ExternalLoad.msg"
  "msg/ExternalLoadArray.msg"
  "msg/StripMotion.msg"
  "msg/StripLoads.msg"
  "srv/StepN.srv"
  "srv/SetRate.srv"
  "srv/Seek.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)
strainbeam_filter_bogus_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
