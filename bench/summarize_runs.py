#!/usr/bin/env python3
"""Table of recorded runs: for each run-name prefix (the folder name without "-sN"), the mean
and standard deviation over seeds of the final evaluation and of the mean of the last three
evaluations.

    python3 bench/summarize_runs.py RUNS_DIR
"""
import csv
import os
import re
import statistics
import sys
from collections import defaultdict


def main():
    root = sys.argv[1]
    groups = defaultdict(list)
    for name in sorted(os.listdir(root)):
        path = os.path.join(root, name, "eval.csv")
        if not os.path.exists(path):
            continue
        with open(path) as f:
            means = [float(r["mean"]) for r in csv.DictReader(f)]
        if means:
            groups[re.sub(r"-s\d+$", "", name)].append((means[-1], statistics.mean(means[-3:])))
    print("| run | seeds | final eval (mean ± std over seeds) | mean of last 3 evals |")
    print("|---|---|---|---|")
    for key in sorted(groups):
        finals = [g[0] for g in groups[key]]
        last3 = [g[1] for g in groups[key]]
        sd = lambda v: statistics.pstdev(v) if len(v) > 1 else 0.0
        print(f"| {key} | {len(finals)} | {statistics.mean(finals):.1f} ± {sd(finals):.1f} "
              f"| {statistics.mean(last3):.1f} ± {sd(last3):.1f} |")


if __name__ == "__main__":
    main()
