#!/usr/bin/env python3
"""Averages the eval.csv of several runs (e.g. seeds) into one run folder for `bpql plot`.

    python3 bench/average_runs.py OUT_DIR RUN_DIR...

OUT_DIR/eval.csv gets, per step present in all runs: the mean over runs of the evaluation
means, their standard deviation across runs, and the min and max of the run means;
OUT_DIR/averaged.json says how many runs were averaged, so that `bpql plot` labels the band
as the std across runs.
"""
import csv
import json
import os
import statistics
import sys


def main():
    if len(sys.argv) < 3:
        sys.exit("usage: average_runs.py OUT_DIR RUN_DIR...")
    out, runs = sys.argv[1], sys.argv[2:]
    curves = []
    for run in runs:
        with open(os.path.join(run, "eval.csv")) as f:
            curves.append({int(r["step"]): float(r["mean"]) for r in csv.DictReader(f)})
    steps = sorted(set.intersection(*(set(c) for c in curves)))
    os.makedirs(out, exist_ok=True)
    rows = ["step,mean,std,min,max\n"]
    for s in steps:
        v = [c[s] for c in curves]
        sd = statistics.pstdev(v) if len(v) > 1 else 0.0
        rows.append(f"{s},{statistics.mean(v):.6g},{sd:.6g},{min(v):.6g},{max(v):.6g}\n")
    # averaged.json tells `bpql plot` that the std is across runs, not over evaluation episodes.
    write_atomically(os.path.join(out, "eval.csv"), "".join(rows))
    write_atomically(os.path.join(out, "averaged.json"),
                     json.dumps({"format": "bpql-averaged-runs/1", "runs": len(runs)}) + "\n")


def write_atomically(path, text):
    """Writes text to path through a temporary file renamed over it."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)

if __name__ == "__main__":
    main()
