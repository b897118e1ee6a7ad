cmake_minimum_required(VERSION 3.20)
project(bpql VERSION 0.1.0 LANGUAGES CXX)

# Optimised by default: Eigen unoptimised is tens of times slower, tests included.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(BPQL_NATIVE "Compile for the build machine's instruction set (-march=native)" ON)
option(BPQL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(BPQL_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED)
find_package(mujoco REQUIRED)  # Debian 12: libmujoco-dev (MuJoCo 2.2)
# Debian's package lists /usr/include/libqhull_r/ as an include directory of mujoco::mujoco
# without depending on libqhull-dev (MuJoCo's public headers do not need it): keep only the
# directories that exist.
get_target_property(BPQL_MUJOCO_INCLUDES mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
set(BPQL_MUJOCO_EXISTING_INCLUDES "")
foreach(dir IN LISTS BPQL_MUJOCO_INCLUDES)
  if(EXISTS "${dir}")
    list(APPEND BPQL_MUJOCO_EXISTING_INCLUDES "${dir}")
  endif()
endforeach()
set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${BPQL_MUJOCO_EXISTING_INCLUDES}")

# SuiteSparse (UMFPACK) has no CMake package on Debian 12: find it by hand.
find_path(UMFPACK_INCLUDE_DIR umfpack.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(UMFPACK_LIBRARY umfpack REQUIRED)
find_library(AMD_LIBRARY amd REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)

# -Wno-maybe-uninitialized: GCC 12 reports a false positive inside its own AVX-512 intrinsics
# headers whenever Eigen vectorises with -march=native.
set(BPQL_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Wno-maybe-uninitialized)

file(GLOB_RECURSE BPQL_LIBRARY_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
list(FILTER BPQL_LIBRARY_SOURCES EXCLUDE REGEX "/src/cli/")
add_library(bpql_core STATIC ${BPQL_LIBRARY_SOURCES})
target_include_directories(bpql_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_include_directories(bpql_core SYSTEM PUBLIC ${UMFPACK_INCLUDE_DIR})
target_link_libraries(bpql_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt
  ${UMFPACK_LIBRARY} ${AMD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY} Threads::Threads OpenMP::OpenMP_CXX
  mujoco::mujoco)
target_compile_options(bpql_core PRIVATE ${BPQL_WARNINGS})
if(BPQL_NATIVE)
  target_compile_options(bpql_core PUBLIC -march=native)
endif()

file(GLOB BPQL_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cpp)
add_executable(bpql ${BPQL_CLI_SOURCES})
target_link_libraries(bpql PRIVATE bpql_core Boost::program_options)
target_compile_options(bpql PRIVATE ${BPQL_WARNINGS})

if(BPQL_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  file(GLOB_RECURSE BPQL_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*.cpp)
  add_executable(bpql_tests ${BPQL_TEST_SOURCES})
  target_link_libraries(bpql_tests PRIVATE bpql_core GTest::gtest GTest::gtest_main)
  target_include_directories(bpql_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(bpql_tests PRIVATE ${BPQL_WARNINGS})
  # The CLI tests run the real executable.
  target_compile_definitions(bpql_tests PRIVATE BPQL_CLI_PATH="$<TARGET_FILE:bpql>"
    BPQL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(bpql_tests bpql)
  include(GoogleTest)
  gtest_discover_tests(bpql_tests DISCOVERY_TIMEOUT 60)
endif()

if(BPQL_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB BPQL_BENCH_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/*.cpp)
  if(BPQL_BENCH_SOURCES)
    add_executable(bpql_bench ${BPQL_BENCH_SOURCES})
    target_link_libraries(bpql_bench PRIVATE bpql_core benchmark::benchmark benchmark::benchmark_main)
    target_compile_options(bpql_bench PRIVATE ${BPQL_WARNINGS})
  endif()
endif()
