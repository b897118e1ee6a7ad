#!/usr/bin/env bash
# A scaled version of the paper's Table 1 on the MuJoCo tasks (not run in CI): trains the chosen
# agents on the chosen tasks, delays and seeds with bpql train, then writes the table
# (table.md: final evaluation and mean of the last three evaluations, mean +- std over seeds)
# and one learning-curve PNG per task and delay (gnuplot).
#
# Usage: bash scripts/reproduce_table1.sh [OUT_DIR]   (default: the clone's runs/table1; a relative
# OUT_DIR is relative to the folder you run the script from, not to the clone)
# Settings come from the environment (defaults in brackets):
#   TASKS   ["InvertedPendulum"]  any of HalfCheetah Walker2d Hopper Swimmer InvertedPendulum Reacher
#   DELAYS  ["9"]                 observation delays d (the paper: 3 6 9)
#   AGENTS  ["bpql augmented-sac delayed-sac normal-sac"]
#   SEEDS   ["0"]                 (the paper: five seeds)
#   STEPS   ["100000"]            agent steps per run (the paper: 1000000)
#   HIDDEN  ["256,256"]           hidden sizes of actor and critics (the paper: 256,256)
#   EVAL_EVERY ["5000"], EVAL_EPISODES ["5"], WARMUP ["10000"], UPDATE_EVERY ["50"]
#   NOISE   ["0"]                 actuator noise std (the paper's Section 5.2: 0.1, 0.15)
#   BUILD   ["build" of the clone]  folder with the bpql executable (relative: to where you are)
#   EXTRA   [""]                  more options for bpql train, e.g. "--threads 2"
# Each run prints its wall time; runs whose eval.csv already covers STEPS are skipped, so an
# interrupted sweep can be started again.
set -euo pipefail
# OUT_DIR and BUILD are taken relative to where the script was started, as a user means them;
# only the default output folder lies in the clone.
here=$(pwd)
absolute() { case $1 in /*) printf '%s' "$1" ;; *) printf '%s/%s' "$here" "$1" ;; esac; }
out=$(absolute "${1:-$(dirname "$0")/../runs/table1}")
[ -n "${BUILD:-}" ] && BUILD=$(absolute "$BUILD")
cd "$(dirname "$0")/.."
TASKS=${TASKS:-InvertedPendulum}
DELAYS=${DELAYS:-9}
AGENTS=${AGENTS:-bpql augmented-sac delayed-sac normal-sac}
SEEDS=${SEEDS:-0}
STEPS=${STEPS:-100000}
HIDDEN=${HIDDEN:-256,256}
EVAL_EVERY=${EVAL_EVERY:-5000}
EVAL_EPISODES=${EVAL_EPISODES:-5}
WARMUP=${WARMUP:-10000}
UPDATE_EVERY=${UPDATE_EVERY:-50}
NOISE=${NOISE:-0}
BUILD=${BUILD:-build}
EXTRA=${EXTRA:-}
bpql="$BUILD/bpql"
[ -x "$bpql" ] || { echo "reproduce_table1: $bpql not found (build first)" >&2; exit 1; }
mkdir -p "$out"
log="$out/wall_times.csv"
[ -f "$log" ] || echo "run,steps,seconds" > "$log"
for task in $TASKS; do
  for d in $DELAYS; do
    for algo in $AGENTS; do
      for seed in $SEEDS; do
        name="$task-$algo-d$d-s$seed"
        dir="$out/$name"
        if [ -f "$dir/eval.csv" ] && [ "$(tail -n 1 "$dir/eval.csv" | cut -d, -f1)" = "$STEPS" ]; then
          echo "$name: done already"
          continue
        fi
        start=$(date +%s)
        if [ -f "$dir/config.json" ]; then
          # An interrupted run: continue it exactly from its resume point.
          "$bpql" train --resume "$dir" --steps "$STEPS" --quiet
        else
          # shellcheck disable=SC2086
          "$bpql" train --env "$task" --algo "$algo" --obs-delay "$d" --seed "$seed" --steps "$STEPS" \
            --hidden "$HIDDEN" --model-hidden "$HIDDEN" --eval-every "$EVAL_EVERY" --eval-episodes "$EVAL_EPISODES" \
            --warmup "$WARMUP" --update-every "$UPDATE_EVERY" --actuator-noise "$NOISE" --quiet $EXTRA --out "$dir"
        fi
        seconds=$(($(date +%s) - start))
        echo "$name,$STEPS,$seconds" >> "$log"
        echo "$name: $seconds s"
      done
    done
  done
done
python3 bench/summarize_runs.py "$out" > "$out/table.md"
cat "$out/table.md"
if command -v gnuplot >/dev/null; then
  for task in $TASKS; do
    for d in $DELAYS; do
      dirs=()
      for algo in $AGENTS; do
        # One curve per agent: the seeds averaged (bench/average_runs.py) when there are several.
        set -- $SEEDS
        if [ $# -gt 1 ]; then
          avg="$out/mean/$task-$algo-d$d"
          mkdir -p "$out/mean"
          seed_dirs=()
          for seed in $SEEDS; do seed_dirs+=("$out/$task-$algo-d$d-s$seed"); done
          python3 bench/average_runs.py "$avg" "${seed_dirs[@]}"
          dirs+=("$avg")
        else
          dirs+=("$out/$task-$algo-d$d-s$1")
        fi
      done
      "$bpql" plot --out "$out/$task-d$d.png" --title "$task, d = $d" "${dirs[@]}"
      echo "curves: $out/$task-d$d.png"
    done
  done
fi
