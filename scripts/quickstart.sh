#!/usr/bin/env bash
# Installs what is missing, builds the `bpql` executable optimised, and runs the main job:
# `bpql verify` on the built-in default toy CDMDP (two-state MDP, delay 2).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target bpql
./build/bpql verify "$@"
