#!/usr/bin/env bash
# Builds everything optimised and runs the whole test suite with CTest: the unit and CLI tests,
# and (label sanitize) the CLI suites rerun against the ASan/UBSan build of the CLI and one
# bounded fuzz run per file reader (`ctest -L sanitize` runs only those), and (label install)
# the installed package used by examples/consumer and the exact library built without MuJoCo.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)"
ctest --test-dir build -j"$(nproc)" --output-on-failure --timeout 900
