cmake_minimum_required(VERSION 3.20)
project(bpql VERSION 0.1.0 LANGUAGES CXX)
# CMake 3.30 and newer (Debian 13's 3.31, pip's 4.x): Boost through Boost's own BoostConfig.cmake,
# which Debian ships for 1.74 and 1.83 alike, not CMake's removed FindBoost.
if(POLICY CMP0167)
  cmake_policy(SET CMP0167 NEW)
endif()

# Optimised by default: Eigen unoptimised is tens of times slower, tests included.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(BPQL_NATIVE "Compile the project's own code for the build machine's instruction set (-march=native; never passed to consumers)" ON)
option(BPQL_DEEP "Build the deep side: bpql_deep (needs MuJoCo), the CLI's train and plot commands and tests/deep" ON)
option(BPQL_AVX512_KERNEL "Compile the deep side's AVX-512 GEMM kernel (used at run time only where the CPU has AVX-512)" ON)
option(BPQL_BUILD_CLI "Build the bpql command-line tool" ON)
option(BPQL_BUILD_TESTS "Build the GoogleTest suite (needs BPQL_BUILD_CLI: the CLI tests run it)" ON)
option(BPQL_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)
option(BPQL_PYTHON "Build the Python package bpql (python/; needs pybind11-dev and python3-dev)" ON)
# The distributed verify engine (`bpql verify --engine petsc`, issue 15): AUTO builds it when
# pkg-config finds Debian's 64-bit-index PETSc (PETSc64) and MPI, ON requires them, OFF leaves it out.
set(BPQL_PETSC AUTO CACHE STRING "Build the PETSc/MPI verify engine: AUTO, ON or OFF")
set_property(CACHE BPQL_PETSC PROPERTY STRINGS AUTO ON OFF)
# SLEPc in the petsc engine (`--petsc-modulus slepc`: the W-norm modulus as a SLEPc SVD): AUTO
# uses Debian's SLEPc64 (libslepc64-real-dev) when pkg-config finds it, ON requires it, OFF
# leaves it out; without it the petsc engine is built all the same and refuses that option.
set(BPQL_SLEPC AUTO CACHE STRING "Use SLEPc in the petsc verify engine (--petsc-modulus slepc): AUTO, ON or OFF")
set_property(CACHE BPQL_SLEPC PROPERTY STRINGS AUTO ON OFF)

include(GNUInstallDirs)
include(${PROJECT_SOURCE_DIR}/cmake/bpqlDependencies.cmake)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
if(BPQL_BUILD_CLI)
  find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
endif()
find_package(Threads REQUIRED)
if(BPQL_DEEP)
  find_package(mujoco QUIET)  # Debian 12 and 13: libmujoco-dev (MuJoCo 2.2.2)
  if(NOT mujoco_FOUND)
    message(FATAL_ERROR "BPQL_DEEP=ON needs MuJoCo's C library (Debian: libmujoco-dev libgl-dev libopengl-dev). "
      "Without it, configure with -DBPQL_DEEP=OFF (pip: -C cmake.define.BPQL_DEEP=OFF) for the exact side alone.")
  endif()
  bpql_fix_mujoco_includes()
endif()
bpql_find_suitesparse()
find_path(UMFPACK_INCLUDE_DIR umfpack.h PATH_SUFFIXES suitesparse REQUIRED)

# -Wno-maybe-uninitialized: GCC 12 reports a false positive inside its own AVX-512 intrinsics
# headers whenever Eigen vectorises with -march=native.
set(BPQL_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion -Wno-maybe-uninitialized)
# `#pragma omp simd` only: the library's threads are its own (include/bpql/support/parallel.hpp), so
# no OpenMP runtime is linked and Eigen starts no OpenMP threads of its own.
set(BPQL_SIMD_FLAGS -fopenmp-simd)
# The instruction-set flag is PRIVATE everywhere (bpql_private_flags): a consumer compiles with
# its own flags.
set(BPQL_ARCH_FLAGS "")
if(BPQL_NATIVE)
  set(BPQL_ARCH_FLAGS -march=native)
endif()
function(bpql_private_flags target)
  target_compile_options(${target} PRIVATE ${BPQL_WARNINGS} ${BPQL_ARCH_FLAGS})
endfunction()
# Eigen's ABI depends on its alignment: with AVX-512 it aligns to 64 bytes and allocates with
# its own aligned malloc, with SSE only to 16 bytes with std::malloc, so a matrix allocated on
# one side of the library boundary and freed on the other corrupts the heap, and fixed-size
# members change the layout of structs. Pinning both values for the libraries and everything
# that links them (PUBLIC, and in the CMake and pkg-config packages) makes the ABI the same
# whatever each side's instruction set.
set(BPQL_EIGEN_ABI_DEFINES EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=64)

# Layering (docs/architecture.md): the exact side is src/exact/<layer>/ with its public headers in
# include/bpql/<layer>/, the deep side src/deep/<layer>/ with include/bpql/deep/<layer>/. A file
# may include its own layer and the layers listed before it, never a later one: the exact side
# never includes the deep side or MuJoCo, and the deep side may include all of the exact side.
# Checked at configure time, cheaply, on every header and source (the BPQL_DEEP=OFF build of the
# install test also proves the exact side builds without MuJoCo).
set(BPQL_EXACT_LAYERS support mdp delay io operators solvers verify tabular)
set(BPQL_DEEP_LAYERS io nn envs agents training)
file(GLOB_RECURSE BPQL_EXACT_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/exact/*.cpp)
# The PETSc engine's sources (src/exact/verify/petsc_*.cpp) are the library bpql_petsc, never bpql_exact.
set(BPQL_PETSC_SOURCES ${BPQL_EXACT_SOURCES})
list(FILTER BPQL_PETSC_SOURCES INCLUDE REGEX "/src/exact/verify/petsc_[^/]*\\.cpp$")
list(FILTER BPQL_EXACT_SOURCES EXCLUDE REGEX "/src/exact/verify/petsc_[^/]*\\.cpp$")
file(GLOB_RECURSE BPQL_DEEP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/deep/*.cpp)
# The build's provenance (bpql --version, bpql.__version__, every run folder's run_info.json): the project version and
# the git commit the build was configured from ("unknown" outside a git checkout). CMake
# configures again when HEAD or the checked-out branch moves, so a commit does not go stale.
set(BPQL_GIT_COMMIT "unknown")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    OUTPUT_VARIABLE bpql_head RESULT_VARIABLE bpql_git_rc OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(bpql_git_rc EQUAL 0 AND bpql_head MATCHES "^[0-9a-f]+$")
    set(BPQL_GIT_COMMIT ${bpql_head})
    execute_process(COMMAND ${GIT_EXECUTABLE} symbolic-ref -q HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      OUTPUT_VARIABLE bpql_ref OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    foreach(bpql_git_file HEAD packed-refs ${bpql_ref})
      execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --path-format=absolute --git-path ${bpql_git_file}
        WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE bpql_git_path OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      if(bpql_git_path AND EXISTS "${bpql_git_path}")
        set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${bpql_git_path}")
      endif()
    endforeach()
  endif()
endif()
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/exact/support/version.cpp PROPERTIES COMPILE_DEFINITIONS
  "BPQL_VERSION=\"${PROJECT_VERSION}\";BPQL_GIT_COMMIT=\"${BPQL_GIT_COMMIT}\"")
# bpql_check_layers(SIDE LAYERS...): SIDE is "exact" or "deep"; every file under the side's layer
# folders is checked against the layers after its own (and, for the exact side, against the deep
# side and MuJoCo).
function(bpql_check_layers side)
  set(layers ${ARGN})
  list(LENGTH layers count)
  if(side STREQUAL "exact")
    set(src_root ${PROJECT_SOURCE_DIR}/src/exact)
    set(inc_root ${PROJECT_SOURCE_DIR}/include/bpql)
    set(prefix "bpql/")
    set(always "(bpql/)?deep/|mujoco")
  else()
    set(src_root ${PROJECT_SOURCE_DIR}/src/deep)
    set(inc_root ${PROJECT_SOURCE_DIR}/include/bpql/deep)
    set(prefix "bpql/deep/")
    set(always "")
  endif()
  file(GLOB stray CONFIGURE_DEPENDS ${src_root}/*.cpp ${src_root}/*.hpp ${inc_root}/*.hpp)
  if(stray)
    message(FATAL_ERROR "Files outside a layer folder (${layers}): ${stray}")
  endif()
  math(EXPR last "${count} - 1")
  foreach(index RANGE ${last})
    list(GET layers ${index} layer)
    set(later "${always}")
    math(EXPR next "${index} + 1")
    if(next LESS count)
      foreach(j RANGE ${next} ${last})
        list(GET layers ${j} above)
        if(later)
          string(APPEND later "|")
        endif()
        string(APPEND later "${prefix}${above}/|${above}/")  # public, and private beside the sources
      endforeach()
    endif()
    if(NOT later)
      continue()
    endif()
    file(GLOB_RECURSE files CONFIGURE_DEPENDS ${src_root}/${layer}/*.cpp ${src_root}/${layer}/*.hpp
         ${inc_root}/${layer}/*.hpp)
    foreach(file IN LISTS files)
      file(STRINGS ${file} upward REGEX "^[ \t]*#[ \t]*include[ \t]*[\"<](${later})")
      if(upward)
        message(FATAL_ERROR "${file} (layer ${side}/${layer}) includes a later layer: ${upward}")
      endif()
    endforeach()
  endforeach()
endfunction()
bpql_check_layers(exact ${BPQL_EXACT_LAYERS})
bpql_check_layers(deep ${BPQL_DEEP_LAYERS})

# The Python module links the static libraries into a shared object, so they are compiled as
# position-independent code; -fno-semantic-interposition keeps calls inside the library
# direct (and inlinable), as they are without -fPIC.
function(bpql_position_independent target suffix)
  if(BPQL_PYTHON AND NOT suffix)
    set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    target_compile_options(${target} PRIVATE -fno-semantic-interposition)
  endif()
endfunction()

# The two libraries under `suffix` ("" for bpql_exact and bpql_deep, "_sanitized" for the
# sanitized copies below, which are built for the generic instruction set as before).
function(bpql_add_libraries suffix)
  set(arch ${BPQL_ARCH_FLAGS})
  if(suffix)
    set(arch "")
  endif()
  add_library(bpql_exact${suffix} STATIC ${BPQL_EXACT_SOURCES})
  target_include_directories(bpql_exact${suffix} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  # src/exact/ holds the exact side's private headers (included as "<layer>/name.hpp").
  target_include_directories(bpql_exact${suffix} PRIVATE ${PROJECT_SOURCE_DIR}/src/exact)
  target_include_directories(bpql_exact${suffix} SYSTEM PRIVATE ${UMFPACK_INCLUDE_DIR})
  target_link_libraries(bpql_exact${suffix} PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt
    Threads::Threads PRIVATE bpql_suitesparse::umfpack)
  target_compile_definitions(bpql_exact${suffix} PUBLIC ${BPQL_EIGEN_ABI_DEFINES})
  target_compile_options(bpql_exact${suffix} PRIVATE ${BPQL_WARNINGS} ${BPQL_SIMD_FLAGS} ${arch})
  set_target_properties(bpql_exact${suffix} PROPERTIES EXPORT_NAME exact)
  bpql_position_independent(bpql_exact${suffix} "${suffix}")
  if(BPQL_DEEP)
    add_library(bpql_deep${suffix} STATIC ${BPQL_DEEP_SOURCES})
    target_link_libraries(bpql_deep${suffix} PUBLIC bpql_exact${suffix} PRIVATE mujoco::mujoco)
    # src/deep/ holds the deep side's private headers (the GEMM kernel's among them), included
    # as "<layer>/name.hpp".
    target_include_directories(bpql_deep${suffix} PRIVATE ${PROJECT_SOURCE_DIR}/src/deep)
    target_compile_definitions(bpql_deep${suffix} PRIVATE BPQL_AVX512_KERNEL=$<BOOL:${BPQL_AVX512_KERNEL}>)
    target_compile_options(bpql_deep${suffix} PRIVATE ${BPQL_WARNINGS} ${BPQL_SIMD_FLAGS} ${arch})
    set_target_properties(bpql_deep${suffix} PROPERTIES EXPORT_NAME deep)
    bpql_position_independent(bpql_deep${suffix} "${suffix}")
  endif()
endfunction()
bpql_add_libraries("")
add_library(bpql::exact ALIAS bpql_exact)
# What the CLI, the tests and the benchmarks link: the deep library where it is built.
if(BPQL_DEEP)
  add_library(bpql::deep ALIAS bpql_deep)
  set(BPQL_ALL bpql_deep)
else()
  set(BPQL_ALL bpql_exact)
endif()

# bpql_petsc: the PETSc engine as its own static library, linked into the CLI and the tests and
# not installed, so bpql_exact and the installed package stay free of MPI. It registers the
# engine with bpql_exact's registry when the runtime starts (StartPetscRuntime).
set(BPQL_PETSC_ENABLED OFF)
if(NOT BPQL_PETSC STREQUAL "OFF")
  find_package(PkgConfig QUIET)
  if(PKG_CONFIG_FOUND)
    pkg_check_modules(BPQL_PETSC_PKG QUIET IMPORTED_TARGET PETSc64)
    pkg_check_modules(BPQL_MPI_PKG QUIET IMPORTED_TARGET mpi)
  endif()
  if(BPQL_PETSC_PKG_FOUND AND BPQL_MPI_PKG_FOUND)
    set(BPQL_PETSC_ENABLED ON)
    message(STATUS "BPQL_PETSC: PETSc64 ${BPQL_PETSC_PKG_VERSION} and MPI found: building the petsc verify engine and its tests")
  elseif(BPQL_PETSC STREQUAL "ON")
    message(FATAL_ERROR "BPQL_PETSC=ON but pkg-config finds no PETSc64 and MPI (Debian: libpetsc64-real-dev libopenmpi-dev)")
  else()
    message(STATUS "BPQL_PETSC: no PETSc64 + MPI found by pkg-config: the petsc verify engine and its tests are left out")
  endif()
endif()
set(BPQL_SLEPC_ENABLED OFF)
if(BPQL_PETSC_ENABLED AND NOT BPQL_SLEPC STREQUAL "OFF")
  pkg_check_modules(BPQL_SLEPC_PKG QUIET IMPORTED_TARGET SLEPc64)
  if(BPQL_SLEPC_PKG_FOUND)
    set(BPQL_SLEPC_ENABLED ON)
    message(STATUS "BPQL_SLEPC: SLEPc64 ${BPQL_SLEPC_PKG_VERSION} found: the petsc engine takes --petsc-modulus slepc")
  elseif(BPQL_SLEPC STREQUAL "ON")
    message(FATAL_ERROR "BPQL_SLEPC=ON but pkg-config finds no SLEPc64 (Debian: libslepc64-real-dev)")
  else()
    message(STATUS "BPQL_SLEPC: no SLEPc64 found by pkg-config: --petsc-modulus slepc is refused")
  endif()
elseif(BPQL_SLEPC STREQUAL "ON")
  message(FATAL_ERROR "BPQL_SLEPC=ON needs the petsc engine (BPQL_PETSC: PETSc64 and MPI)")
endif()
if(BPQL_PETSC_ENABLED)
  add_library(bpql_petsc STATIC ${BPQL_PETSC_SOURCES})
  target_link_libraries(bpql_petsc PUBLIC bpql_exact PRIVATE PkgConfig::BPQL_PETSC_PKG PkgConfig::BPQL_MPI_PKG)
  # SLEPc only here (src/exact/verify/petsc_slepc.cpp); bpql_petsc is static and not installed,
  # so its link dependencies reach the CLI and the tests that link it, and nothing else.
  target_compile_definitions(bpql_petsc PRIVATE BPQL_SLEPC=$<BOOL:${BPQL_SLEPC_ENABLED}>)
  if(BPQL_SLEPC_ENABLED)
    target_link_libraries(bpql_petsc PRIVATE PkgConfig::BPQL_SLEPC_PKG)
  endif()
  target_include_directories(bpql_petsc PRIVATE ${PROJECT_SOURCE_DIR}/src/exact)
  target_compile_options(bpql_petsc PRIVATE ${BPQL_WARNINGS} ${BPQL_SIMD_FLAGS} ${BPQL_ARCH_FLAGS})
endif()

if(BPQL_BUILD_TESTS AND NOT BPQL_BUILD_CLI)
  message(FATAL_ERROR "BPQL_BUILD_TESTS needs BPQL_BUILD_CLI (the CLI tests run the executable)")
endif()
# The CLI: the commands, their options and the one exit path are the static library bpql_cli
# (not installed; the tests link it to test its pieces), and src/cli/main.cpp, which only hands
# the command line to it, is the executable. Without the deep side the train, eval and plot commands
# are left out.
file(GLOB BPQL_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cpp)
if(NOT BPQL_DEEP)
  list(FILTER BPQL_CLI_SOURCES EXCLUDE REGEX "/(train|plot|eval|report)_[a-z_]*\\.cpp$")
endif()
set(BPQL_CLI_MAIN ${PROJECT_SOURCE_DIR}/src/cli/main.cpp)
set(BPQL_CLI_LIBRARY_SOURCES ${BPQL_CLI_SOURCES})
list(REMOVE_ITEM BPQL_CLI_LIBRARY_SOURCES ${BPQL_CLI_MAIN})
if(BPQL_BUILD_CLI)
  add_library(bpql_cli STATIC ${BPQL_CLI_LIBRARY_SOURCES})
  target_link_libraries(bpql_cli PUBLIC ${BPQL_ALL} Boost::program_options)
  target_compile_definitions(bpql_cli PRIVATE BPQL_DEEP=$<BOOL:${BPQL_DEEP}> BPQL_PETSC=$<BOOL:${BPQL_PETSC_ENABLED}>)
  if(BPQL_PETSC_ENABLED)
    target_link_libraries(bpql_cli PUBLIC bpql_petsc)
  endif()
  bpql_private_flags(bpql_cli)
  add_executable(bpql ${BPQL_CLI_MAIN})
  target_link_libraries(bpql PRIVATE bpql_cli)
  bpql_private_flags(bpql)
endif()

if(BPQL_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  file(GLOB_RECURSE BPQL_TEST_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/*.cpp)
  if(NOT BPQL_DEEP)
    list(FILTER BPQL_TEST_SOURCES EXCLUDE REGEX "/tests/deep/|/tests/cli/(train|plot|eval|report)_[a-z_]*test\\.cpp$")
  endif()
  # The PETSc engine's tests are their own executable (below), never part of bpql_tests.
  list(FILTER BPQL_TEST_SOURCES EXCLUDE REGEX "/tests/exact/verify/petsc_[^/]*\\.cpp$")
  add_executable(bpql_tests ${BPQL_TEST_SOURCES})
  target_link_libraries(bpql_tests PRIVATE bpql_cli ${BPQL_ALL} GTest::gtest GTest::gtest_main)
  # src/ for the private headers that tests exercise directly (deep/nn/gemm.hpp, cli/*.hpp).
  target_include_directories(bpql_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src)
  bpql_private_flags(bpql_tests)
  # The CLI tests run the real executable.
  target_compile_definitions(bpql_tests PRIVATE BPQL_CLI_PATH="$<TARGET_FILE:bpql>"
    BPQL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" BPQL_AVX512_KERNEL=$<BOOL:${BPQL_AVX512_KERNEL}>
    BPQL_DEEP=$<BOOL:${BPQL_DEEP}>)
  add_dependencies(bpql_tests bpql)
  include(GoogleTest)
  gtest_discover_tests(bpql_tests DISCOVERY_TIMEOUT 60)

  # The PETSc engine against the single-process engines under mpiexec with 1, 2 and 3 ranks
  # (tests/exact/verify/petsc_engine_test.cpp has its own main: PetscInitialize).
  if(BPQL_PETSC_ENABLED)
    add_executable(bpql_petsc_tests ${PROJECT_SOURCE_DIR}/tests/exact/verify/petsc_engine_test.cpp)
    target_link_libraries(bpql_petsc_tests PRIVATE bpql_petsc bpql_exact GTest::gtest PkgConfig::BPQL_PETSC_PKG
      PkgConfig::BPQL_MPI_PKG)
    target_include_directories(bpql_petsc_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src/exact)
    target_compile_definitions(bpql_petsc_tests PRIVATE BPQL_CLI_PATH="$<TARGET_FILE:bpql>")
    bpql_private_flags(bpql_petsc_tests)
    add_dependencies(bpql_petsc_tests bpql)
    find_program(BPQL_MPIEXEC NAMES mpiexec mpirun REQUIRED)
    # The launcher's flags: Open MPI 4 (Debian 12) takes -q, which silences its reports; Open
    # MPI 5 (Debian 13) refuses it. Probed once, with the two flags both need here (root in CI,
    # more ranks than cores).
    set(BPQL_MPIEXEC_FLAGS --oversubscribe --allow-run-as-root)
    execute_process(COMMAND ${BPQL_MPIEXEC} -q ${BPQL_MPIEXEC_FLAGS} -n 1 true RESULT_VARIABLE bpql_mpiexec_q
                    OUTPUT_QUIET ERROR_QUIET TIMEOUT 60)
    if(bpql_mpiexec_q EQUAL 0)
      list(PREPEND BPQL_MPIEXEC_FLAGS -q)
    endif()
    list(JOIN BPQL_MPIEXEC_FLAGS " " BPQL_MPIEXEC_FLAGS_TEXT)
    message(STATUS "mpiexec for the petsc tests: ${BPQL_MPIEXEC} ${BPQL_MPIEXEC_FLAGS_TEXT}")
    # Shared memory between the ranks of one machine, never TCP (Open MPI 5 warns on stderr when
    # it finds no pairing of interfaces, as in containers); the copy mechanism under both names
    # (vader in Open MPI 4, sm in 5).
    set(BPQL_MPI_TEST_ENV "OMP_NUM_THREADS=1;OMPI_MCA_btl=^tcp;OMPI_MCA_btl_vader_single_copy_mechanism=none"
        "OMPI_MCA_btl_sm_single_copy_mechanism=none;BPQL_MPIEXEC_FLAGS=${BPQL_MPIEXEC_FLAGS_TEXT}")
    # One thread per rank (OMP_NUM_THREADS=1): the ranks are the parallelism, and the single-
    # process reference engines each rank runs would otherwise spin a second thread per rank on
    # two cores, which under load slowed the 2-rank test past its timeout.
    foreach(ranks IN ITEMS 1 2 3)
      add_test(NAME petsc_engine_${ranks}_ranks
        COMMAND ${BPQL_MPIEXEC} ${BPQL_MPIEXEC_FLAGS} -n ${ranks} $<TARGET_FILE:bpql_petsc_tests>)
      set_tests_properties(petsc_engine_${ranks}_ranks PROPERTIES LABELS petsc TIMEOUT 300
        ENVIRONMENT "${BPQL_MPI_TEST_ENV};OMPI_MCA_mpi_yield_when_idle=1")
    endforeach()
    # The CLI under mpiexec: refusals (one line, exit 2, from rank 0) and a 2-rank document.
    add_test(NAME verify_petsc_cli
      COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/verify_petsc_cli_test.sh $<TARGET_FILE:bpql> ${BPQL_MPIEXEC}
              $<IF:$<BOOL:${BPQL_SLEPC_ENABLED}>,slepc,no-slepc>)
    set_tests_properties(verify_petsc_cli PROPERTIES LABELS petsc TIMEOUT 600 ENVIRONMENT "${BPQL_MPI_TEST_ENV}")
    add_test(NAME verify_petsc_out
      COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/verify_petsc_out_test.sh $<TARGET_FILE:bpql> ${BPQL_MPIEXEC}
              ${PROJECT_SOURCE_DIR}/tests/cli/petsc_out_check.py "${BPQL_PETSC_PKG_PREFIX}")
    set_tests_properties(verify_petsc_out PROPERTIES LABELS petsc TIMEOUT 300 SKIP_RETURN_CODE 77
      ENVIRONMENT "${BPQL_MPI_TEST_ENV}")
  endif()

  if(BPQL_DEEP)
    # The installed package as a consumer sees it, and the exact library configured and built
    # without MuJoCo (scripts/install_test.sh). COST: the longest tests, started first.
    add_test(NAME install_consumer
      COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/install_test.sh consumer ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
    add_test(NAME install_exact_only
      COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/install_test.sh exact-only ${PROJECT_SOURCE_DIR})
    set_tests_properties(install_consumer install_exact_only PROPERTIES LABELS install TIMEOUT 900 COST 10000
      ENVIRONMENT "BPQL_CXX=${CMAKE_CXX_COMPILER};BPQL_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}")
    # The deep products through Eigen although this CPU has the kernel (BPQL_GEMM=eigen), as on
    # a machine without AVX-512: the same tests must pass (the kernel's own tests skip).
    add_test(NAME deep_tests_eigen_gemm
      COMMAND bpql_tests "--gtest_filter=GemmDispatchTest.*:*GemmTest.*:GemmNanTest.*:MlpTest.*")
    set_tests_properties(deep_tests_eigen_gemm PROPERTIES LABELS gemm ENVIRONMENT "BPQL_GEMM=eigen" TIMEOUT 900)
  endif()
  # scripts/setup.sh: the names it picks per Debian release, and this machine's set-up.
  add_test(NAME setup_script COMMAND bash ${PROJECT_SOURCE_DIR}/tests/scripts/setup_test.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(setup_script PROPERTIES LABELS setup TIMEOUT 120)
  # The size rules: no source file over 800 lines, no function over 120 (issue 30).
  find_program(BPQL_PYTHON3_FOR_CHECKS NAMES python3 REQUIRED)
  add_test(NAME source_sizes COMMAND ${BPQL_PYTHON3_FOR_CHECKS} ${PROJECT_SOURCE_DIR}/tests/scripts/source_sizes_test.py
                                     ${PROJECT_SOURCE_DIR})
  set_tests_properties(source_sizes PROPERTIES LABELS style TIMEOUT 120)
  # The parallel runtime's lock-free hand-offs under ThreadSanitizer: its own tests, built from
  # its one source file (seconds to build), with more threads than cores.
  add_executable(bpql_parallel_tsan ${PROJECT_SOURCE_DIR}/src/exact/support/parallel.cpp
    ${PROJECT_SOURCE_DIR}/tests/exact/support/parallel_test.cpp)
  target_include_directories(bpql_parallel_tsan PRIVATE ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(bpql_parallel_tsan PRIVATE Eigen3::Eigen fmt::fmt Threads::Threads GTest::gtest GTest::gtest_main)
  target_compile_options(bpql_parallel_tsan PRIVATE ${BPQL_WARNINGS} -fsanitize=thread -O1 -g1)
  target_link_options(bpql_parallel_tsan PRIVATE -fsanitize=thread)
  add_test(NAME parallel_tsan COMMAND bpql_parallel_tsan)
  set_tests_properties(parallel_tsan PROPERTIES LABELS sanitize TIMEOUT 300 ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1"
    FAIL_REGULAR_EXPRESSION "ThreadSanitizer")
endif()

if(BPQL_PYTHON)
  add_subdirectory(python)
endif()

# Sanitizer builds (issue 10): the same library and CLI sources once more with AddressSanitizer
# and UndefinedBehaviorSanitizer, so the CLI test suites can rerun against the sanitized CLI and
# the fuzz targets in fuzz/ can feed mutated files to every reader. -O1 keeps them fast enough for
# CI; -fno-sanitize-recover makes the first report fatal, so it cannot scroll by unnoticed.
option(BPQL_SANITIZE_TESTS "Build the sanitized CLI and the fuzz targets and test them (label sanitize)" ON)
option(BPQL_LIBFUZZER "Link the fuzz targets with libFuzzer (needs clang as the C++ compiler)" OFF)
if(BPQL_BUILD_TESTS AND BPQL_SANITIZE_TESTS AND NOT BPQL_DEEP)
  message(STATUS "BPQL_DEEP=OFF: no sanitized build (its CLI suites and fuzz targets need the deep side)")
endif()
if(BPQL_BUILD_TESTS AND BPQL_SANITIZE_TESTS AND BPQL_DEEP)
  # -g1 (line tables, enough for the sanitizers' stack traces) instead of -g: the full debug
  # information of Eigen's templates made this copy a good part of the CI build's time.
  set(BPQL_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g1)
  if(BPQL_LIBFUZZER)
    list(APPEND BPQL_SANITIZE_FLAGS -fsanitize=fuzzer-no-link)  # coverage feedback for libFuzzer
  endif()
  bpql_add_libraries(_sanitized)
  foreach(lib IN ITEMS bpql_exact_sanitized bpql_deep_sanitized)
    target_compile_options(${lib} PUBLIC ${BPQL_SANITIZE_FLAGS})
    target_link_options(${lib} PUBLIC -fsanitize=address,undefined)
    # Unity batches: each Eigen kernel is instantiated and optimised once per batch instead of
    # once per file, which is most of this copy's build time (it is built only for the tests).
    set_target_properties(${lib} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
  endforeach()

  # The sanitized CLI compiles the CLI's sources itself (bpql_cli is built from unsanitized
  # objects).
  add_executable(bpql_sanitized ${BPQL_CLI_SOURCES})
  target_link_libraries(bpql_sanitized PRIVATE bpql_deep_sanitized Boost::program_options)
  target_compile_definitions(bpql_sanitized PRIVATE BPQL_DEEP=1)
  target_compile_options(bpql_sanitized PRIVATE ${BPQL_WARNINGS})

  # One executable per reader: fuzz/<name>_fuzz.cpp defines LLVMFuzzerTestOneInput and its seeds;
  # fuzz/driver.cpp is the deterministic mutation driver used with GCC (libFuzzer brings its own).
  file(GLOB BPQL_FUZZ_TARGETS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/fuzz/*_fuzz.cpp)
  add_library(bpql_fuzz_common STATIC ${PROJECT_SOURCE_DIR}/fuzz/fuzz_common.cpp)
  target_link_libraries(bpql_fuzz_common PUBLIC bpql_deep_sanitized)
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
  if(NOT BPQL_DEEP)
    list(FILTER BPQL_BENCH_SOURCES EXCLUDE REGEX "/deep_[^/]*\\.cpp$")
  endif()
  if(BPQL_BENCH_SOURCES)
    add_executable(bpql_bench ${BPQL_BENCH_SOURCES})
    target_link_libraries(bpql_bench PRIVATE ${BPQL_ALL} benchmark::benchmark benchmark::benchmark_main)
    bpql_private_flags(bpql_bench)
  endif()
endif()

# Installation: public headers (include/bpql/; private headers live beside the sources; the
# PETSc engine's runtime header is left out with bpql_petsc, which is not installed), both
# libraries, the CLI, a CMake package (find_package(bpql CONFIG COMPONENTS exact deep)) and one
# pkg-config file per library. The packages carry the Eigen ABI definitions, never -march.
include(CMakePackageConfigHelpers)
set(BPQL_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/bpql)
if(BPQL_DEEP)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/bpql DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          FILES_MATCHING PATTERN "*.hpp" PATTERN "petsc_runtime.hpp" EXCLUDE)
  install(TARGETS bpql_deep EXPORT bpqlDeepTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT bpqlDeepTargets NAMESPACE bpql:: DESTINATION ${BPQL_CMAKE_DIR})
else()
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/bpql DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          FILES_MATCHING PATTERN "*.hpp" PATTERN "deep" EXCLUDE PATTERN "petsc_runtime.hpp" EXCLUDE)
endif()
install(TARGETS bpql_exact EXPORT bpqlExactTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT bpqlExactTargets NAMESPACE bpql:: DESTINATION ${BPQL_CMAKE_DIR})
if(BPQL_BUILD_CLI)
  install(TARGETS bpql RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/bpqlConfig.cmake.in
  ${PROJECT_BINARY_DIR}/bpqlConfig.cmake INSTALL_DESTINATION ${BPQL_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/bpqlConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/bpqlConfig.cmake ${PROJECT_BINARY_DIR}/bpqlConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/bpqlDependencies.cmake DESTINATION ${BPQL_CMAKE_DIR})
# pkg-config: the prefix is found from the .pc file's own place, so `cmake --install --prefix`
# may pick any prefix after configuring.
file(RELATIVE_PATH BPQL_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
list(TRANSFORM BPQL_EIGEN_ABI_DEFINES PREPEND -D OUTPUT_VARIABLE BPQL_PC_DEFINES)
list(JOIN BPQL_PC_DEFINES " " BPQL_PC_DEFINES)
set(BPQL_PC_FILES bpql-exact)
if(BPQL_DEEP)
  list(APPEND BPQL_PC_FILES bpql-deep)
endif()
foreach(pc IN LISTS BPQL_PC_FILES)
  configure_file(${PROJECT_SOURCE_DIR}/cmake/${pc}.pc.in ${PROJECT_BINARY_DIR}/${pc}.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/${pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endforeach()
