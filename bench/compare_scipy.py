#!/usr/bin/env python3
"""Side by side: `bpql verify --engine matrix-free` against the obvious scipy approach.

For each delay, one Garnet(50, 3, 5) problem with a softmax policy is written by `bpql`
(so both tools solve the same problem), then solved by both. Prints, per size, the scipy
time (building B and P-bar, GMRES for rho and V-bar, beta values), bpql's time for the same
quantities, bpql's time for everything it computes, both peak memories, and the ratio.

usage: python3 bench/compare_scipy.py [--delays 6 8] [--bpql build/bpql] [--scipy-timeout 900]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

SAME = ("stationary (classes + Krylov)", "belief stream (R-bar, Gram)", "beta values", "augmented values (Krylov)")


def timed(cmd, timeout):
    """Runs cmd under /usr/bin/time; returns (stdout, peak bytes, status)."""
    full = ["/usr/bin/time", "-f", "%M"] + cmd
    try:
        p = subprocess.run(full, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, None, "timeout"
    peak = int(p.stderr.strip().splitlines()[-1]) * 1024 if p.stderr.strip() else None
    return p.stdout, peak, "ok" if p.returncode == 0 else f"exit {p.returncode}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--delays", type=int, nargs="+", default=[6, 8])
    ap.add_argument("--bpql", default=os.path.join(os.path.dirname(__file__), "..", "build", "bpql"))
    ap.add_argument("--scipy-timeout", type=float, default=900)
    args = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    print(f"{'d':>3} {'j':>10} | {'scipy s':>9} {'scipy peak':>10} | {'bpql same s':>11} {'bpql all s':>10} "
          f"{'bpql peak':>9} | {'ratio (same)':>12}")
    with tempfile.TemporaryDirectory() as tmp:
        for d in args.delays:
            mdp, pol, out = (os.path.join(tmp, f) for f in ("mdp.json", f"pol{d}.json", f"out{d}.json"))
            base = [args.bpql, "verify", "--garnet", "50,3,5", "--seed", "1", "--delay", str(d), "--policy",
                    "softmax:1:1", "--engine", "matrix-free", "--quiet"]
            subprocess.run(base + ["--write-mdp", mdp, "--write-policy", pol], check=True)
            _, bpql_peak, status = timed(base + ["--json", out], None)
            diag = json.load(open(out))["diagnostics"]
            phases = diag["seconds_by_phase"]
            same = sum(phases[k] for k in SAME)
            ours_all = diag["seconds_total"]
            sout, scipy_peak, sstatus = timed(["/usr/bin/python3", os.path.join(here, "scipy_reference.py"), mdp, pol,
                                               str(d)], args.scipy_timeout)
            if sstatus == "ok":
                r = json.loads(sout)
                scipy_s = r["total_s"]
                ref = json.load(open(out))["beta_values"]
                err = max(abs(a - b) for a, b in zip(ref, r["beta_values"]))
                ratio = f"{scipy_s / same:12.1f}"
                note = f"  (beta values agree to {err:.1e})"
            else:
                scipy_s, ratio, note = float("nan"), f"{'-':>12}", f"  (scipy: {sstatus})"
            gib = lambda b: f"{b / 2**30:8.2f}G" if b else f"{'-':>9}"
            print(f"{d:3d} {50 * 3**d:10d} | {scipy_s:9.2f} {gib(scipy_peak):>10} | {same:11.2f} {ours_all:10.2f} "
                  f"{gib(bpql_peak):>9} | {ratio}{note}")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
