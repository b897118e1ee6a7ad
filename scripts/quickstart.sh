#!/usr/bin/env bash
# Installs what is missing, builds the `bpql` executable optimised, installs the Python package
# (with its own `bpql` executable) for the python3 on PATH with pip (scripts/install_python.sh),
# and runs the main job: `bpql verify` on the built-in default toy CDMDP (two-state MDP, delay 2).
# Afterwards, in a new shell: `python3 -c "import bpql"` and `bpql --help`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# ccache (installed by setup.sh) lets the pip build reuse the objects of build/.
# The same compiler path for both (ccache keys on it; CMake versions differ in the one they pick).
if [ -z "${CMAKE_CXX_COMPILER_LAUNCHER:-}" ] && command -v ccache >/dev/null; then
  export CMAKE_CXX_COMPILER_LAUNCHER=ccache
fi
export CXX=${CXX:-$(command -v g++)}
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target bpql
bash scripts/install_python.sh >&2
./build/bpql verify "$@"
