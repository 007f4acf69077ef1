# --------------------------------------------------------------------------
# Workaround for a defect in the ROS 2 Jazzy PyPI wheels: the exported
# *__rosidl_generator_py imported targets carry include paths of the wheel
# build machine's Python (/opt/python/cp311-cp311/include/python3.11 and
# /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include) in
# INTERFACE_INCLUDE_DIRECTORIES, and CMake stops with "Imported target ...
# includes non-existent path". Drop every non-existent /opt/python/cp*-cp*/
# entry from every imported target of this directory (the real Python and
# NumPy include dirs come from rosidl_generator_py's own find_package(Python3)).
# Called right after the find_package calls and once more after
# rosidl_generate_interfaces, which loads further targets (service_msgs); the
# check itself only happens at generate time, after this file is processed.
# --------------------------------------------------------------------------
function(strainbeam_filter_bogus_include_dirs)
  get_property(_imported DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _imported)
    get_target_property(_incs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _incs)
      continue()
    endif()
    set(_kept "")
    set(_dropped "")
    foreach(_dir IN LISTS _incs)
      if(_dir MATCHES "^/opt/python/cp[0-9]+-cp[0-9]+/" AND NOT EXISTS "${_dir}")
        list(APPEND _dropped "${_dir}")
      else()
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    if(_dropped)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
      message(STATUS "${PROJECT_NAME}: dropped wheel-build include dirs from ${_target}: ${_dropped}")
    endif()
  endforeach()
endfunction()
