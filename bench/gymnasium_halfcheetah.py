#!/usr/bin/env python3
"""BPQL on Gymnasium's HalfCheetah-v5 beside the built-in HalfCheetah (issue 31, docs/mujoco.md).

    python3 bench/gymnasium_halfcheetah.py record RUNS_DIR [--steps 100000] [--seeds 0,1,2]
        BPQL, observation delay 9, the trainer's defaults (256x256, one update per step after
        the warm-up), on "HalfCheetah" (built-in, C++) and "HalfCheetah-v5" (gymnasium.make,
        called by the trainer through Python) with the same seeds: run folders
        RUNS_DIR/{builtin,gymnasium}-sN (eval.csv, run_summary.json); then
        python3 bench/summarize_runs.py RUNS_DIR tabulates them.
    python3 bench/gymnasium_halfcheetah.py step-cost [--steps 20000] [--repeats 3]
        The environment's share alone: warm-up-only runs (random actions, no update) of both
        tasks, alternating so that a change of the machine's speed hits both; the median
        seconds per 1000 steps, the extra microseconds per step of the Python environment and
        the ratio, measured in one run.

Needs bpql with the gymnasium and mujoco extras (pip install 'bpql[gymnasium,mujoco]')."""
import argparse
import json
import os
import statistics
import time

import bpql

TASKS = {"builtin": "HalfCheetah", "gymnasium": "HalfCheetah-v5"}


def record(args):
    os.makedirs(args.runs, exist_ok=True)
    for seed in [int(s) for s in args.seeds.split(",")]:
        for label, env in TASKS.items():
            out = os.path.join(args.runs, f"{label}-s{seed}")
            if os.path.exists(os.path.join(out, "run_summary.json")):
                continue  # done by an earlier call: the record resumes where it stopped
            start = time.perf_counter()
            if os.path.exists(os.path.join(out, "resume")):
                result = bpql.resume(out, steps=args.steps)
            else:
                result = bpql.train(env, obs_delay=args.delay, steps=args.steps, seed=seed, out=out,
                                    eval_every=5000, eval_episodes=5)
            print(json.dumps({"run": f"{label}-s{seed}", "final": result.final, "seconds": round(result.seconds, 1),
                              "steps_per_second": round(result.steps_per_second, 1),
                              "wall_s": round(time.perf_counter() - start, 1)}), flush=True)


def step_cost(args):
    times = {label: [] for label in TASKS}
    for _ in range(args.repeats):
        for label, env in TASKS.items():
            start = time.perf_counter()
            bpql.train(env, obs_delay=args.delay, steps=args.steps, seed=0, warmup=args.steps,
                       update_after=args.steps + 1, eval_every=args.steps, eval_episodes=1)
            times[label].append(time.perf_counter() - start)
    median = {label: statistics.median(t) for label, t in times.items()}
    per_1000 = {label: 1000 * m / args.steps for label, m in median.items()}
    print(json.dumps({"steps": args.steps, "repeats": args.repeats, "median_s_per_1000_steps": per_1000,
                      "extra_us_per_step": 1e6 * (median["gymnasium"] - median["builtin"]) / args.steps,
                      "ratio": median["gymnasium"] / median["builtin"]}, indent=1))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    r = sub.add_parser("record")
    r.add_argument("runs")
    r.add_argument("--steps", type=int, default=100000)
    r.add_argument("--seeds", default="0,1,2")
    r.add_argument("--delay", type=int, default=9)
    c = sub.add_parser("step-cost")
    c.add_argument("--steps", type=int, default=20000)
    c.add_argument("--repeats", type=int, default=3)
    c.add_argument("--delay", type=int, default=9)
    args = parser.parse_args()
    record(args) if args.what == "record" else step_cost(args)


if __name__ == "__main__":
    main()
