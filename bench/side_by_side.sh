#!/usr/bin/env bash
# One BPQL update (batch 256, 256x256, obs 17, act 6, d = 9): this library against the same
# update in PyTorch, in one run, with the ratio. Needs python3-torch (Debian). Debian's torch
# links the reference BLAS unless an optimised libblas.so.3 is found first: set OPENBLAS_DIR to
# a folder holding OpenBLAS's libblas.so.3 (e.g. unpacked from libopenblas0-pthread with
# `apt-get download` and `dpkg -x`, leaving the system's BLAS alternative alone). OpenBLAS
# 0.3.21 picks its AVX2 kernels on this processor; OPENBLAS_CORETYPE=SkylakeX selects AVX-512.
#
# PyTorch is measured in every split of at most THREADS threads between its own intra-op
# threads and OpenBLAS's (with both at 2 the four threads fight over two cores), and the ratio
# is taken against its best. Rounds alternate the two tools, since this VM's speed drifts.
# Each round also measures one core's FMA peak (benchmark FmaPeak) for the share of the peak.
#   OPENBLAS_DIR=... bash bench/side_by_side.sh [BUILD_DIR] [THREADS] [ROUNDS]
set -euo pipefail
build=${1:-build}
threads=${2:-2}
rounds=${3:-1}
if [ "$threads" -ge 2 ]; then splits="1:1 1:2 2:1 2:2"; else splits="1:1"; fi
for round in $(seq "$rounds"); do
  read -r ours gflops peak < <("$build/bpql_bench" --benchmark_filter="DeepUpdate/bpql/$threads/|FmaPeak" \
          --benchmark_min_time=5 --benchmark_format=json 2>/dev/null |
        /usr/bin/python3 -c 'import json,sys
b={x["name"].split("/")[0]:x for x in json.load(sys.stdin)["benchmarks"]}
print("%.1f %.1f %.1f" % (b["DeepUpdate"]["updates/s"], b["DeepUpdate"]["GFLOP/s"], b["FmaPeak"]["GFLOP/s"]))')
  share=$(/usr/bin/python3 -c "print(f'{100 * $gflops / ($peak * $threads):.0f}')")
  echo "round $round: bpql (C++) threads=$threads: $ours updates/s, $gflops GFLOP/s," \
       "$share % of $threads x the measured FMA peak ($peak GFLOP/s per core)"
  best=0
  for split in $splits; do
    torch_threads=${split%:*}
    blas_threads=${split#*:}
    line=$(LD_LIBRARY_PATH="${OPENBLAS_DIR:-}${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" \
      OPENBLAS_CORETYPE="${OPENBLAS_CORETYPE:-SkylakeX}" OPENBLAS_NUM_THREADS="$blas_threads" \
      /usr/bin/python3 "$(dirname "$0")/bpql_update_torch.py" --threads "$torch_threads" --seconds 10)
    rate=$(echo "$line" | sed -E 's/.*: ([0-9.]+) updates\/s/\1/')
    echo "round $round: pytorch intra-op threads=$torch_threads, OpenBLAS threads=$blas_threads: $rate updates/s"
    best=$(/usr/bin/python3 -c "print(max($best, $rate))")
  done
  /usr/bin/python3 -c "print(f'round $round: ratio C++ ($threads threads) / best PyTorch: {$ours / $best:.2f}x')"
done
