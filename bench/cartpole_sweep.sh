#!/usr/bin/env bash
# Recorded runs of docs/benchmarks-deep.md: discrete BPQL (and discrete augmented SAC for
# comparison) on CartPole-v1 with observation delays 15 and 25, 3 seeds, 50k steps, 64x64;
# random start actions (a constant push topples the pole within the first d steps).
# Usage: bash bench/cartpole_sweep.sh BUILD_DIR OUT_DIR
set -euo pipefail
build=${1:-build}
out=${2:-runs/cartpole}
mkdir -p "$out"
common=(--env cartpole --start-actions random --steps 50000 --warmup 1000 --update-after 1000 --update-every 1 --eval-every 5000 --eval-episodes 10 --hidden 64,64 --quiet)
for seed in 0 1 2; do
  for d in 15 25; do
    for algo in bpql augmented-sac; do
      "$build/bpql" train --algo "$algo" --obs-delay "$d" --seed "$seed" "${common[@]}" --overwrite --out "$out/$algo-d$d-s$seed"
    done
  done
done
