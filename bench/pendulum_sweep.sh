#!/usr/bin/env bash
# Recorded learning runs of docs/benchmarks-deep.md: Pendulum with observation delays 3, 6, 9
# for the delayed agents (and sac without delay), 3 seeds each, 20k steps, 64x64 networks.
# DELAYS, AGENTS, SEEDS and STEPS (default 20000) choose other cells (issue 16's: DELAYS="3 9 25" AGENTS="bpql ad-sac
# vdpo augmented-sac" SAC=0); ad-sac runs with the auxiliary delay AUX_DIV-th of the delay
# (--aux-delay d/AUX_DIV, rounded down; default 3). SAC=0 leaves out the undelayed sac runs.
# Runs that finished (run_summary.json present) are kept, so an interrupted sweep goes on.
# Usage: [DELAYS=...] [AGENTS=...] [SEEDS=...] bash bench/pendulum_sweep.sh BUILD_DIR OUT_DIR
set -euo pipefail
build=${1:-build}
out=${2:-runs/pendulum}
delays=${DELAYS:-3 6 9}
agents=${AGENTS:-bpql augmented-sac delayed-sac normal-sac}
seeds=${SEEDS:-0 1 2}
aux_div=${AUX_DIV:-3}
mkdir -p "$out"
common=(--env pendulum --steps "${STEPS:-20000}" --warmup 1000 --update-after 1000 --update-every 1 --eval-every 2000 --eval-episodes 10 --hidden 64,64 --model-hidden 64,64 --quiet)
train() {  # folder, options...
  local dir=$1; shift
  [ -f "$dir/run_summary.json" ] && return 0
  local t0; t0=$(date +%s.%N)
  "$build/bpql" train "$@" "${common[@]}" --overwrite --out "$dir"
  printf '%s,%.1f\n' "$(basename "$dir")" "$(echo "$(date +%s.%N) - $t0" | bc)" >> "$out/wall_times.csv"
}
for seed in $seeds; do
  [ "${SAC:-1}" = 1 ] && train "$out/sac-d0-s$seed" --algo sac --seed "$seed"
  for d in $delays; do
    for algo in $agents; do
      extra=()
      [ "$algo" = ad-sac ] && extra=(--aux-delay $((d / aux_div)))
      train "$out/$algo-d$d-s$seed" --algo "$algo" --obs-delay "$d" --seed "$seed" "${extra[@]}"
    done
  done
done
