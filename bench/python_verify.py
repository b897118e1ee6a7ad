#!/usr/bin/env python3
"""Side by side: `bpql.verify` from Python against `bpql verify` (the CLI), same problem.

Both compute everything of the bpql-verify/1 contract for Garnet(50, 3, 5), seed 1, a softmax
policy, at each delay; the CLI writes no JSON (--quiet, no --json) and Python builds no dict,
so the difference is the binding's overhead (argument handling, the policy's construction,
handing the arrays to numpy). Runs alternate (CLI, Python, CLI, ...) so that a change of the
machine's speed hits both; prints the best and median of each and the ratio of the medians.
A third column, optional (--scipy), runs bench/scipy_reference.py on the same files.

usage: python3 bench/python_verify.py [--delays 8 10]
       [--repeats 3] [--bpql build/bpql] [--threads 1] [--scipy]
(with bpql installed for that python3: bash scripts/quickstart.sh or pip install .; or, after a
CMake build, PYTHONPATH=build/python python3, the build's module being for the python3 CMake found)
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import bpql


def time_cli(cli, delay, threads):
    start = time.perf_counter()
    subprocess.run([cli, "verify", "--garnet", "50,3,5", "--seed", "1", "--discount", "0.95", "--delay",
                    str(delay), "--policy", "softmax:1:1", "--threads", str(threads), "--quiet"], check=True)
    return time.perf_counter() - start


def time_python(delay, threads):
    start = time.perf_counter()
    mdp = bpql.garnet(50, 3, 5, 1, gamma=0.95)
    result = bpql.verify(mdp, delay, policy="softmax:1:1", threads=threads)
    assert result.stationary.shape[0] == 50 * 3 ** delay
    return time.perf_counter() - start


def time_scipy(cli, delay, folder):
    mdp, policy = os.path.join(folder, "mdp.json"), os.path.join(folder, "policy.json")
    subprocess.run([cli, "verify", "--garnet", "50,3,5", "--seed", "1", "--discount", "0.95", "--delay",
                    str(delay), "--policy", "softmax:1:1", "--quiet", "--write-mdp", mdp, "--write-policy", policy],
                   check=True)
    here = os.path.dirname(os.path.abspath(__file__))
    start = time.perf_counter()
    subprocess.run([sys.executable, os.path.join(here, "scipy_reference.py"), mdp, policy, str(delay)], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--delays", type=int, nargs="+", default=[8, 10])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--bpql", default="build/bpql")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--scipy", action="store_true")
    args = parser.parse_args()
    print(f"| delay | j | CLI median (best) s | Python median (best) s | Python / CLI |"
          + (" scipy s |" if args.scipy else ""))
    print("|---|---|---|---|---|" + ("---|" if args.scipy else ""))
    for delay in args.delays:
        cli, py = [], []
        for _ in range(args.repeats):
            cli.append(time_cli(args.bpql, delay, args.threads))
            py.append(time_python(delay, args.threads))
        extra = ""
        if args.scipy:
            with tempfile.TemporaryDirectory() as folder:
                extra = f" {time_scipy(args.bpql, delay, folder):.2f} |"
        ratio = statistics.median(py) / statistics.median(cli)
        print(f"| {delay} | {50 * 3 ** delay} | {statistics.median(cli):.3f} ({min(cli):.3f}) | "
              f"{statistics.median(py):.3f} ({min(py):.3f}) | {ratio:.3f} |{extra}", flush=True)


if __name__ == "__main__":
    main()
