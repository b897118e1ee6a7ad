#!/usr/bin/env bash
# Recorded learning runs of docs/deep.md: Pendulum with observation delays 3, 6, 9 for the
# delayed agents (and sac without delay), 3 seeds each, 20k steps, 64x64 networks.
# Usage: bash bench/pendulum_sweep.sh BUILD_DIR OUT_DIR
set -euo pipefail
build=${1:-build}
out=${2:-runs/pendulum}
mkdir -p "$out"
common=(--env pendulum --steps 20000 --warmup 1000 --update-after 1000 --update-every 1 --eval-every 2000 --eval-episodes 10 --hidden 64,64 --model-hidden 64,64 --quiet)
for seed in 0 1 2; do
  "$build/bpql" train --algo sac --seed "$seed" "${common[@]}" --overwrite --out "$out/sac-d0-s$seed"
  for d in 3 6 9; do
    for algo in bpql augmented-sac delayed-sac normal-sac; do
      "$build/bpql" train --algo "$algo" --obs-delay "$d" --seed "$seed" "${common[@]}" --overwrite --out "$out/$algo-d$d-s$seed"
    done
  done
done
