# Dependencies that Debian 12 ships without a usable CMake package, shared by the project's
# CMakeLists.txt and the installed bpqlConfig.cmake (so a consumer finds them the same way).

# SuiteSparse (UMFPACK) has no CMake package on Debian 12: imported targets found by hand, so the
# exported bpql targets name them instead of absolute library paths of the build machine.
macro(bpql_find_suitesparse)
  if(NOT TARGET bpql_suitesparse::umfpack)
    find_library(BPQL_UMFPACK_LIBRARY umfpack REQUIRED)
    find_library(BPQL_AMD_LIBRARY amd REQUIRED)
    find_library(BPQL_SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)
    foreach(_bpql_lib IN ITEMS umfpack amd suitesparseconfig)
      string(TOUPPER ${_bpql_lib} _bpql_upper)
      add_library(bpql_suitesparse::${_bpql_lib} UNKNOWN IMPORTED)
      set_target_properties(bpql_suitesparse::${_bpql_lib} PROPERTIES
        IMPORTED_LOCATION "${BPQL_${_bpql_upper}_LIBRARY}")
    endforeach()
    set_property(TARGET bpql_suitesparse::umfpack APPEND PROPERTY
      INTERFACE_LINK_LIBRARIES bpql_suitesparse::amd bpql_suitesparse::suitesparseconfig)
  endif()
endmacro()

# Debian's MuJoCo package lists /usr/include/libqhull_r/ as an include directory of
# mujoco::mujoco without depending on libqhull-dev (MuJoCo's public headers do not need it):
# keep only the directories that exist, or CMake refuses the target.
macro(bpql_fix_mujoco_includes)
  if(TARGET mujoco::mujoco)
    get_target_property(_bpql_mujoco_includes mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
    set(_bpql_existing "")
    foreach(_bpql_dir IN LISTS _bpql_mujoco_includes)
      if(EXISTS "${_bpql_dir}")
        list(APPEND _bpql_existing "${_bpql_dir}")
      endif()
    endforeach()
    set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_bpql_existing}")
  endif()
endmacro()
