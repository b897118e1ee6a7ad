#!/usr/bin/env bash
# The installation as a consumer sees it (CTest tests with label install, issue 12):
#   install_test.sh consumer SOURCE_DIR BUILD_DIR
#     installs BUILD_DIR into a temporary prefix, checks what was installed, then configures,
#     builds (-O2, no -march) and runs examples/consumer against it with find_package, and
#     compiles examples/consumer with pkg-config (bpql-exact, bpql-deep).
#   install_test.sh exact-only SOURCE_DIR
#     configures the project with BPQL_DEEP=OFF and MuJoCo hidden from CMake, builds and
#     installs the exact library alone, and runs the exact part of the consumer against it.
# BPQL_CXX and BPQL_LAUNCHER (set by CTest) pick the compiler and compiler launcher (ccache).
set -euo pipefail
mode=$1
src=$(cd "$2" && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/bpql-install.XXXXXX")
trap 'rm -rf "$work"' EXIT
fail() { echo "install_test: $*" >&2; exit 1; }
cmake_args=()
[ -n "${BPQL_CXX:-}" ] && cmake_args+=("-DCMAKE_CXX_COMPILER=$BPQL_CXX")
[ -n "${BPQL_LAUNCHER:-}" ] && cmake_args+=("-DCMAKE_CXX_COMPILER_LAUNCHER=$BPQL_LAUNCHER")
cxx=${BPQL_CXX:-g++}

# No instruction-set flag may reach a consumer, through CMake or pkg-config.
check_no_march() {  # $1: a consumer build folder, or - to read flags from stdin
  if [ "$1" = - ]; then
    if grep -q -- '-march\|-mavx\|-mfma' ; then fail "pkg-config flags carry an instruction-set flag"; fi
  elif grep -rq -- '-march\|-mavx\|-mfma' "$1"/CMakeFiles/*/flags.make; then
    fail "the consumer's compile flags carry an instruction-set flag: $(grep -rh -- '-march\|-mavx' "$1"/CMakeFiles/*/flags.make)"
  fi
}

run_consumer() {  # $1 prefix, $2 ON/OFF (deep component), extra cmake arguments after
  local prefix=$1 deep=$2
  shift 2
  cmake -S "$src/examples/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
    -DCONSUMER_DEEP="$deep" "${cmake_args[@]}" "$@" >"$work/consumer-configure.log" ||
    { cat "$work/consumer-configure.log"; fail "the consumer does not configure against $prefix"; }
  check_no_march "$work/consumer"
  cmake --build "$work/consumer" >/dev/null || fail "the consumer does not build"
  "$work/consumer/consumer" "$src/examples/two-state.json" || fail "the consumer failed"
}

pkg_config_exact_only() {  # $1 prefix
  PKG_CONFIG_PATH=$(dirname "$(find "$1" -name bpql-exact.pc)")
  export PKG_CONFIG_PATH
  pkg-config --cflags --libs bpql-exact | check_no_march -
  # shellcheck disable=SC2046  # pkg-config's output is a list of words
  "$cxx" -std=c++20 -O2 "$src/examples/consumer/exact_only.cpp" $(pkg-config --cflags --libs bpql-exact) \
    -o "$work/exact_only" || fail "exact_only.cpp does not build with pkg-config bpql-exact"
  "$work/exact_only" || fail "exact_only failed"
}

case $mode in
  consumer)
    build=$3
    prefix=$work/prefix
    cmake --install "$build" --prefix "$prefix" >/dev/null
    for f in include/bpql/verify/verify.hpp include/bpql/deep/envs/env.hpp bin/bpql; do
      [ -e "$prefix/$f" ] || fail "$f not installed"
    done
    [ -z "$(find "$prefix/include" -name gemm.hpp)" ] || fail "the private GEMM header was installed"
    for f in libbpql_exact.a libbpql_deep.a cmake/bpql/bpqlConfig.cmake cmake/bpql/bpqlConfigVersion.cmake \
             pkgconfig/bpql-exact.pc pkgconfig/bpql-deep.pc; do
      [ -n "$(find "$prefix" -path "*/lib*/$f")" ] || fail "lib/$f not installed"
    done
    run_consumer "$prefix" ON
    pkg_config_exact_only "$prefix"
    pkg-config --cflags --libs bpql-deep | check_no_march -
    # shellcheck disable=SC2046
    "$cxx" -std=c++20 -O2 -DCONSUMER_DEEP=1 "$src/examples/consumer/main.cpp" $(pkg-config --cflags --libs bpql-deep) \
      -o "$work/consumer_pc" || fail "main.cpp does not build with pkg-config bpql-deep"
    "$work/consumer_pc" "$src/examples/two-state.json" >/dev/null || fail "the pkg-config consumer failed"
    echo "install_test: consumer OK (find_package and pkg-config, -O2 without -march)"
    ;;
  exact-only)
    # Unoptimised, generic and in two unity batches (one per core): this checks the layering
    # and the packaging, not speed, and keeps the extra build of the exact library short.
    cmake -S "$src" -B "$work/build" -DBPQL_DEEP=OFF -DCMAKE_DISABLE_FIND_PACKAGE_mujoco=ON \
      -DBPQL_BUILD_CLI=OFF -DBPQL_BUILD_TESTS=OFF -DBPQL_BUILD_BENCHMARKS=OFF -DBPQL_PYTHON=OFF -DBPQL_NATIVE=OFF \
      -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O0 -DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=11 \
      "${cmake_args[@]}" >"$work/configure.log" ||
      { cat "$work/configure.log"; fail "BPQL_DEEP=OFF does not configure without MuJoCo"; }
    if grep -qi '^mujoco_DIR:PATH=/' "$work/build/CMakeCache.txt"; then fail "MuJoCo was found although disabled"; fi
    cmake --build "$work/build" -j2 >"$work/build.log" || { tail -50 "$work/build.log"; fail "the exact library does not build"; }
    prefix=$work/prefix
    cmake --install "$work/build" --prefix "$prefix" >/dev/null
    [ -e "$prefix/include/bpql/verify/verify.hpp" ] || fail "exact headers not installed"
    [ ! -e "$prefix/include/bpql/deep" ] || fail "deep headers installed with BPQL_DEEP=OFF"
    [ -z "$(find "$prefix" -name 'libbpql_deep*' -o -name 'bpqlDeepTargets*' -o -name bpql-deep.pc)" ] ||
      fail "deep library or package files installed with BPQL_DEEP=OFF"
    run_consumer "$prefix" OFF -DCMAKE_DISABLE_FIND_PACKAGE_mujoco=ON
    pkg_config_exact_only "$prefix"
    echo "install_test: exact-only OK (BPQL_DEEP=OFF, MuJoCo disabled)"
    ;;
  *) fail "unknown mode $mode" ;;
esac
