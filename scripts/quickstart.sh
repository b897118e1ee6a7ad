#!/usr/bin/env bash
# Installs what is missing, builds the `bpql` executable optimised, and runs the main job:
# `bpql verify` on the built-in default toy CDMDP (two-state MDP, delay 2). It also builds the
# Python package and installs it for /usr/bin/python3 (scripts/install_python.sh), so that
# `python3 -c "import bpql"` works in a new shell.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target bpql bpql_python
bash scripts/install_python.sh build >&2
./build/bpql verify "$@"
