#!/usr/bin/env python3
"""Parallel speed on a machine that is not idle: 1 against 2 threads under four loads.

Runs, at 1 and at 2 threads, the exact engine's operator benchmarks (bpql_bench), the deep
update benchmark (bpql_bench DeepUpdate/bpql), one end-to-end `bpql verify` and one `bpql
train`, under each condition:
  idle    nothing else on purpose;
  busy    one CPU-bound process at normal priority (a shell loop);
  memory  one memory-bound process (a 512 MB array streamed in a loop);
  copy    a second copy of the same measurement, started at the same moment.
It prints one table (speed, higher is better) with the ratio 2 threads / 1 thread, which
issue 11 asks to be >= 0.95 under every load.

  python3 bench/load_harness.py [--bin build [--bin OTHER ...]] [--repeats 3] [--train-repeats 1]
                                [--only operators,update,verify,train]
                                [--conditions idle,busy,memory,copy] [--markdown]

Several --bin folders (e.g. a copy of an older build) are measured side by side, cell by cell
and interleaved, so that the comparison is made in one run.
Commands are argument lists (no shell); the only text they take is from this file.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

CONDITIONS = ["idle", "busy", "memory", "copy"]


def start_load(kind):
    """Starts the background load of a condition; returns the processes to stop."""
    if kind == "busy":
        return [subprocess.Popen(["bash", "-c", "while :; do :; done"])]
    if kind == "memory":
        code = ("import numpy as np\n"
                "a = np.ones(1 << 26)\n"  # 512 MB: far beyond any cache
                "while True:\n"
                "    a += 1.0\n")
        # Debian's python3 (numpy from python3-numpy), whatever runs this script.
        python = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else sys.executable
        return [subprocess.Popen([python, "-c", code])]
    return []


def stop(processes):
    for p in processes:
        p.kill()
        p.wait()


class Measurement:
    """One measured command: speed(threads, copy_index) -> a list of argv and a parser."""

    def __init__(self, name, unit, argv, env, parse):
        self.name, self.unit, self.argv, self.env, self.parse = name, unit, argv, env, parse


def bench_measurement(binary, name, filter_for, counter):
    def argv(threads, out):
        return [binary, "--benchmark_filter=" + filter_for(threads), "--benchmark_min_time=1",
                "--benchmark_format=json", "--benchmark_out=" + out, "--benchmark_out_format=json"]

    def parse(out, elapsed):
        with open(out) as f:
            runs = json.load(f)["benchmarks"]
        if counter == "items":
            # The operators' mean speed: the harmonic mean of items/s (each item weighted alike).
            return statistics.harmonic_mean([r["items_per_second"] for r in runs]) / 1e6
        return statistics.mean(r[counter] for r in runs)

    return Measurement(name, "M items/s" if counter == "items" else counter, argv,
                       lambda threads: {"OMP_NUM_THREADS": str(threads)}, parse)


def timed_measurement(name, make_argv, env):
    def parse(out, elapsed):
        return 1.0 / elapsed

    return Measurement(name, "runs/s", make_argv, env, parse)


def measurements(bin_dir, only):
    bench = os.path.join(bin_dir, "bpql_bench")
    cli = os.path.join(bin_dir, "bpql")
    all_ = [
        bench_measurement(bench, "operators d=8", lambda t:
                          "Operator(Chain|ChainTranspose|Belief|BeliefTranspose)MatrixFree/n:50/m:3/d:8/b:5$",
                          "items"),
        bench_measurement(bench, "update bpql", lambda t: "DeepUpdate/bpql/%d/real_time$" % t, "updates/s"),
        timed_measurement("verify d=8", lambda t, out: [
            cli, "verify", "--garnet", "50,3,5", "--seed", "1", "--delay", "8", "--policy", "softmax:1:1",
            "--quiet", "--json", out], lambda t: {"OMP_NUM_THREADS": str(t)}),
        timed_measurement("train HalfCheetah", lambda t, out: [
            cli, "train", "--env", "HalfCheetah", "--algo", "bpql", "--obs-delay", "9", "--steps", "3500",
            "--warmup", "1000", "--update-after", "1000", "--eval-every", "0", "--threads", str(t),
            "--quiet", "--out", out + ".run", "--overwrite"], lambda t: {}),
    ]
    keys = {"operators": 0, "update": 1, "verify": 2, "train": 3}
    return [all_[keys[k]] for k in only]


def run_once(m, threads, copies, scratch):
    """Starts `copies` copies at once; returns the first copy's speed."""
    procs = []
    for c in range(copies):
        out = os.path.join(scratch, "%s-%d-%d.json" % (m.name.replace(" ", "_"), threads, c))
        env = dict(os.environ)
        env.pop("OMP_NUM_THREADS", None)
        env.update(m.env(threads))
        start = time.monotonic()
        p = subprocess.Popen(m.argv(threads, out), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        procs.append((p, out, start))
    speeds = []
    for p, out, start in procs:
        _, err = p.communicate()
        elapsed = time.monotonic() - start
        if p.returncode != 0 or (m.unit != "runs/s" and os.path.getsize(out) == 0):
            raise SystemExit("load_harness: %s failed (exit %d): %s" % (m.name, p.returncode, err.decode()[-400:]))
        speeds.append(m.parse(out, elapsed))
    return speeds[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", action="append", help="folder with bpql and bpql_bench (repeatable; default build)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per cell; the median is shown")
    ap.add_argument("--train-repeats", type=int, default=1, help="runs per cell of the 10-second train")
    ap.add_argument("--only", default="operators,update,verify,train")
    ap.add_argument("--conditions", default=",".join(CONDITIONS))
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = ap.parse_args()
    bins = args.bin or ["build"]
    per_bin = {b: measurements(b, args.only.split(",")) for b in bins}
    conditions = args.conditions.split(",")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bpql-load-") as scratch:
        for cond in conditions:
            load = start_load(cond)
            try:
                time.sleep(0.5 if load else 0.0)  # let the load reach its steady state
                for k in range(len(per_bin[bins[0]])):
                    name = per_bin[bins[0]][k].name
                    repeats = args.train_repeats if name.startswith("train") else args.repeats
                    # Interleaved (bins, then 1 and 2 threads, per repeat): drifts of a noisy
                    # machine hit every column alike.
                    samples = {(b, t): [] for b in bins for t in (1, 2)}
                    for _ in range(repeats):
                        for b in bins:
                            for t in (1, 2):
                                samples[(b, t)].append(run_once(per_bin[b][k], t, 2 if cond == "copy" else 1, scratch))
                    for b in bins:
                        m = per_bin[b][k]
                        one, two = statistics.median(samples[(b, 1)]), statistics.median(samples[(b, 2)])
                        rows.append((cond, m, one, two, two / one, b))
                        print("%-7s %-18s %-14s 1 thread %10.3f  2 threads %10.3f  %s  ratio %.2f" %
                              (cond, m.name, b, one, two, m.unit, two / one), file=sys.stderr, flush=True)
            finally:
                stop(load)
    if args.markdown:
        print("| load | measurement | build | unit | 1 thread | 2 threads | 2 / 1 |")
        print("|---|---|---|---|---|---|---|")
        for cond, m, one, two, ratio, b in rows:
            print("| %s | %s | %s | %s | %.3g | %.3g | **%.2f** |" % (cond, m.name, b, m.unit, one, two, ratio))
    else:
        for cond, m, one, two, ratio, b in rows:
            print("%-7s %-18s %-14s %-10s %10.4g %10.4g %6.2f" % (cond, m.name, b, m.unit, one, two, ratio))
    for b in bins:
        worst = min((r for r in rows if r[0] != "idle" and r[5] == b), key=lambda r: r[4], default=None)
        if worst:
            print("%s: worst loaded ratio %.2f (%s, %s)" % (b, worst[4], worst[0], worst[1].name))


if __name__ == "__main__":
    main()
