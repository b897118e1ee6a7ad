#!/usr/bin/env bash
# Builds everything optimised and runs the whole test suite with CTest: the unit and CLI tests,
# (label python) the Python suite against the package installed by pip into fresh venvs
# (scripts/python_envs.sh: a wheel for the python3 on PATH, `pip install .` for Debian's
# /usr/bin/python3), (label sanitize) the CLI suites rerun against the ASan/UBSan build of the
# CLI and one bounded fuzz run per file reader, (label petsc) the MPI engine under mpiexec, and
# (label install) the installed C++ package used by examples/consumer and the exact library
# built without MuJoCo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# ccache (setup.sh installs it) lets the pip builds of the Python package reuse build/'s objects.
# The same compiler path for both (ccache keys on it; CMake versions differ in the one they pick).
if [ -z "${CMAKE_CXX_COMPILER_LAUNCHER:-}" ] && command -v ccache >/dev/null; then
  export CMAKE_CXX_COMPILER_LAUNCHER=ccache
fi
export CXX=${CXX:-$(command -v g++)}
# No test runs the benchmarks, so CI does not build them (the dev preset and a plain configure do).
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DBPQL_BUILD_BENCHMARKS=OFF \
  "-DBPQL_PYTHON_TEST_INTERPRETERS=$(bash scripts/python_envs.sh list build)" >/dev/null
cmake --build build -j"$(nproc)"
bash scripts/python_envs.sh make build
ctest --test-dir build -j"$(nproc)" --output-on-failure --timeout 900
