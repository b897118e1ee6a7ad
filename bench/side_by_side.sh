#!/usr/bin/env bash
# One BPQL update (batch 256, 256x256, obs 17, act 6, d = 9): this library against the same
# update in PyTorch, in one run, with the ratio. Needs python3-torch (Debian). Debian's torch
# links the reference BLAS unless an optimised libblas.so.3 is found first: set OPENBLAS_DIR to
# a folder holding OpenBLAS's libblas.so.3 (e.g. unpacked from libopenblas0-pthread with
# `apt-get download` and `dpkg -x`, leaving the system's BLAS alternative alone). OpenBLAS
# 0.3.21 picks its AVX2 kernels on this processor; OPENBLAS_CORETYPE=SkylakeX selects AVX-512.
#   OPENBLAS_DIR=... bash bench/side_by_side.sh [BUILD_DIR] [THREADS]
set -euo pipefail
build=${1:-build}
threads=${2:-2}
ours=$("$build/bpql_bench" --benchmark_filter="DeepUpdate/bpql/$threads/" --benchmark_min_time=5 \
        --benchmark_format=json 2>/dev/null |
      /usr/bin/python3 -c 'import json,sys; b=json.load(sys.stdin)["benchmarks"][0]; print("%.1f" % b["updates/s"])')
echo "bpql (C++, Eigen) threads=$threads: $ours updates/s"
torch_line=$(LD_LIBRARY_PATH="${OPENBLAS_DIR:-}${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" \
  OPENBLAS_CORETYPE="${OPENBLAS_CORETYPE:-SkylakeX}" OPENBLAS_NUM_THREADS="$threads" \
  /usr/bin/python3 "$(dirname "$0")/bpql_update_torch.py" --threads "$threads" --seconds 10)
echo "$torch_line"
theirs=$(echo "$torch_line" | sed -E 's/.*: ([0-9.]+) updates\/s/\1/')
/usr/bin/python3 -c "print(f'ratio C++ / PyTorch: {$ours / $theirs:.2f}x')"
