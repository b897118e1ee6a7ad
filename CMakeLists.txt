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
# The library from all its sources under `name` (bpql_core, and the sanitized copy below).
function(bpql_add_library name)
  add_library(${name} STATIC ${BPQL_LIBRARY_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_include_directories(${name} SYSTEM PUBLIC ${UMFPACK_INCLUDE_DIR})
  target_link_libraries(${name} PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt
    ${UMFPACK_LIBRARY} ${AMD_LIBRARY} ${SUITESPARSECONFIG_LIBRARY} Threads::Threads OpenMP::OpenMP_CXX
    mujoco::mujoco)
  target_compile_options(${name} PRIVATE ${BPQL_WARNINGS})
endfunction()
bpql_add_library(bpql_core)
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

# Sanitizer builds (issue 10): the same library and CLI sources once more with AddressSanitizer
# and UndefinedBehaviorSanitizer, so the CLI test suites can rerun against the sanitized CLI and
# the fuzz targets in fuzz/ can feed mutated files to every reader. -O1 keeps them fast enough for
# CI; -fno-sanitize-recover makes the first report fatal, so it cannot scroll by unnoticed.
option(BPQL_SANITIZE_TESTS "Build the sanitized CLI and the fuzz targets and test them (label sanitize)" ON)
option(BPQL_LIBFUZZER "Link the fuzz targets with libFuzzer (needs clang as the C++ compiler)" OFF)
if(BPQL_BUILD_TESTS AND BPQL_SANITIZE_TESTS)
  set(BPQL_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g)
  if(BPQL_LIBFUZZER)
    list(APPEND BPQL_SANITIZE_FLAGS -fsanitize=fuzzer-no-link)  # coverage feedback for libFuzzer
  endif()
  bpql_add_library(bpql_core_sanitized)
  target_compile_options(bpql_core_sanitized PUBLIC ${BPQL_SANITIZE_FLAGS})
  target_link_options(bpql_core_sanitized PUBLIC -fsanitize=address,undefined)

  add_executable(bpql_sanitized ${BPQL_CLI_SOURCES})
  target_link_libraries(bpql_sanitized PRIVATE bpql_core_sanitized Boost::program_options)
  target_compile_options(bpql_sanitized PRIVATE ${BPQL_WARNINGS})

  # One executable per reader: fuzz/<name>_fuzz.cpp defines LLVMFuzzerTestOneInput and its seeds;
  # fuzz/driver.cpp is the deterministic mutation driver used with GCC (libFuzzer brings its own).
  file(GLOB BPQL_FUZZ_TARGETS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/fuzz/*_fuzz.cpp)
  add_library(bpql_fuzz_common STATIC ${PROJECT_SOURCE_DIR}/fuzz/fuzz_common.cpp)
  target_link_libraries(bpql_fuzz_common PUBLIC bpql_core_sanitized)
  target_compile_options(bpql_fuzz_common PRIVATE ${BPQL_WARNINGS})
  add_custom_target(bpql_fuzz)
  # Targets that fail on a known bug: still built, registered with CTest as disabled (ctest
  # lists them as "Not Run (Disabled)"), never silently dropped. Empty while none is known
  # (mlp_file and agent_folder were listed until Mlp::Load checked layer sizes, Mlp::CheckSizes).
  set(BPQL_FUZZ_KNOWN_FAILURES "" CACHE STRING "Fuzz targets failing on a known, reported bug")
  if(BPQL_FUZZ_KNOWN_FAILURES)
    message(STATUS "Fuzz targets disabled on known bugs (see CMakeLists.txt): ${BPQL_FUZZ_KNOWN_FAILURES}")
  endif()
  set(BPQL_SANITIZER_ENV
    "ASAN_OPTIONS=abort_on_error=0:detect_leaks=1:exitcode=86:max_allocation_size_mb=1024:allocator_may_return_null=0"
    "UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1:exitcode=87")
  foreach(target_source IN LISTS BPQL_FUZZ_TARGETS)
    get_filename_component(target_name ${target_source} NAME_WE)
    string(REGEX REPLACE "_fuzz$" "" reader ${target_name})
    if(BPQL_LIBFUZZER)
      add_executable(bpql_fuzz_${reader} ${target_source})
      target_link_options(bpql_fuzz_${reader} PRIVATE -fsanitize=fuzzer)
    else()
      add_executable(bpql_fuzz_${reader} ${target_source} ${PROJECT_SOURCE_DIR}/fuzz/driver.cpp)
    endif()
    target_link_libraries(bpql_fuzz_${reader} PRIVATE bpql_fuzz_common)
    target_compile_options(bpql_fuzz_${reader} PRIVATE ${BPQL_WARNINGS})
    add_dependencies(bpql_fuzz bpql_fuzz_${reader})
    if(NOT BPQL_LIBFUZZER)
      # Bounded: a fixed count of deterministic mutants (the same every run), and a time cap
      # that only stops early on a slow machine. The count is chosen so all targets together
      # take well under 3 minutes on two cores; fuzz/README.md says how to run longer.
      add_test(NAME fuzz_${reader}
        COMMAND bpql_fuzz_${reader} --iterations 3000 --max-seconds 60 --input-timeout 20 --seed 1
                --corpus ${PROJECT_SOURCE_DIR}/examples --artifacts ${CMAKE_BINARY_DIR}/fuzz-artifacts)
      set_tests_properties(fuzz_${reader} PROPERTIES LABELS "sanitize;fuzz" TIMEOUT 300
        ENVIRONMENT "${BPQL_SANITIZER_ENV}"
        FAIL_REGULAR_EXPRESSION "runtime error|AddressSanitizer|LeakSanitizer")
      if(reader IN_LIST BPQL_FUZZ_KNOWN_FAILURES)
        set_tests_properties(fuzz_${reader} PROPERTIES DISABLED TRUE)
      endif()
    endif()
  endforeach()

  # The CLI test suites once more, against the sanitized CLI (tests/cli_run.hpp reads BPQL_CLI).
  # A sanitizer report changes the CLI's exit status (86, 87), which fails the test's expectation,
  # and Cli() fails the test outright when a run's output holds a report (BPQL_CLI_SANITIZED).
  add_dependencies(bpql_tests bpql_sanitized)
  add_test(NAME cli_tests_sanitized
    COMMAND bpql_tests "--gtest_filter=*CommandTest.*:*CliTest.*")
  set_tests_properties(cli_tests_sanitized PROPERTIES LABELS "sanitize" TIMEOUT 900
    ENVIRONMENT "BPQL_CLI=$<TARGET_FILE:bpql_sanitized>;BPQL_CLI_SANITIZED=1;${BPQL_SANITIZER_ENV}"
    FAIL_REGULAR_EXPRESSION "runtime error|AddressSanitizer|LeakSanitizer")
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
