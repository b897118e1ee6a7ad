#!/usr/bin/env bash
# `bpql verify --engine petsc` under mpiexec (CTest verify_petsc_cli): bad input and refusals
# exit 2 with exactly one line on stderr (from rank 0) and nothing on stdout, no rank hangs
# (each run under `timeout`), and a run on 2 ranks prints one report and writes one
# bpql-verify/1 document whose every number is the matrix-free engine's to 1e-9 relative, with
# the shell operators and with --petsc-operators assembled (refused without --engine petsc);
# --petsc-modulus slepc on 2 ranks (SLEPC = slepc: the build has SLEPc) gives the same document
# but the modulus, which is the explicit engine's exact one to 1e-8 relative, and names its
# method; without SLEPc (no-slepc) it is refused with one line.
# usage: verify_petsc_cli_test.sh BPQL MPIEXEC [slepc|no-slepc]
set -uo pipefail
bpql=$1
mpiexec=$2
slepc=${3:-slepc}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
run() { timeout 120 "$mpiexec" -q --oversubscribe --allow-run-as-root "$@"; }
fail() { echo "FAIL: $*"; exit 1; }

expect_refusal() {  # ranks, expected message fragment, bpql verify options...
  local ranks=$1 fragment=$2
  shift 2
  run -n "$ranks" "$bpql" verify --engine petsc "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  [ "$rc" -eq 2 ] || fail "verify --engine petsc $* on $ranks ranks: exit $rc, not 2 ($(cat "$work/err"))"
  [ "$(wc -l <"$work/err")" -eq 1 ] || fail "verify --engine petsc $* on $ranks ranks: stderr is not one line: $(cat "$work/err")"
  grep -q -- "$fragment" "$work/err" || fail "verify --engine petsc $*: stderr lacks '$fragment': $(cat "$work/err")"
  [ ! -s "$work/out" ] || fail "verify --engine petsc $*: wrote to stdout"
}

expect_refusal 2 "--alpha" --alpha -1
expect_refusal 2 "--engine petsc: needs --delay >= 1" --delay 0
expect_refusal 2 "--petsc-modulus: 'lanczos' is not power or slepc" --petsc-modulus lanczos
if [ "$slepc" = no-slepc ]; then
  expect_refusal 2 "--petsc-modulus slepc: this build has no SLEPc" --petsc-modulus slepc
fi
for ranks in 2 3; do
  expect_refusal "$ranks" "unrecognised option '--bogus'" --bogus
  expect_refusal "$ranks" "petsc, per rank of $ranks" --toy ring --delay 5 --memory-limit 4K --json "$work/none.json"
done
[ ! -e "$work/none.json" ] || fail "a refused run wrote its JSON"
expect_refusal 2 "--petsc-operators: 'dense' is not shell or assembled" --petsc-operators dense
# The engine generates the CLI's softmax policy itself: a temperature whose logits could
# overflow is refused up front, on every rank alike.
expect_refusal 2 "softmax temperature 1e-310 is not finite and >= 1e-300" --policy softmax:1:1e-310
expect_refusal 2 "assembled operators" --toy ring --delay 5 --memory-limit 4K --petsc-operators assembled
for kind in assembled shell; do
  timeout 120 "$bpql" verify --toy ring --delay 2 --petsc-operators "$kind" >"$work/out" 2>"$work/err"
  rc=$?
  [ "$rc" -eq 2 ] || fail "--petsc-operators $kind without --engine petsc: exit $rc, not 2"
  { [ "$(wc -l <"$work/err")" -eq 1 ] && grep -q -- "--petsc-operators: only with --engine petsc" "$work/err"; } ||
    fail "--petsc-operators $kind without --engine petsc: stderr is not the one line: $(cat "$work/err")"
  [ ! -s "$work/out" ] || fail "--petsc-operators $kind without --engine petsc: wrote to stdout"
done

problem=(--garnet 12,3,3 --seed 5 --delay 3 --alpha 0.3 --krylov-tolerance 1e-13 --modulus-iterations 200)
timeout 120 "$bpql" verify --engine matrix-free "${problem[@]}" --quiet --json "$work/mf.json" || fail "matrix-free run"
for kind in shell assembled; do
run -n 2 "$bpql" verify --engine petsc "${problem[@]}" --petsc-operators "$kind" --json "$work/petsc.json" \
  >"$work/out" 2>"$work/err" || fail "2 ranks, $kind: exit $? ($(cat "$work/err"))"
[ "$(grep -c '^BPQL exact verifier' "$work/out")" -eq 1 ] || fail "2 ranks: the report is not printed once"
grep -q "engine: petsc, 2 MPI ranks" "$work/out" || fail "2 ranks: the report does not name the engine and ranks"
if [ "$kind" = assembled ]; then
  grep -q "operators assembled (MPIAIJ)" "$work/out" || fail "2 ranks: the report does not name the assembled operators"
fi
python3 - "$work/petsc.json" "$work/mf.json" <<'PY' || fail "2 ranks, $kind: the document differs from the matrix-free engine's"
import json, sys
def flat(v):
    if isinstance(v, list):
        for e in v: yield from flat(e)
    else: yield v
p, f = (json.load(open(x)) for x in sys.argv[1:3])
assert p["diagnostics"]["engine"] == "petsc" and p["format"] == "bpql-verify/1"
for key in ["stationary", "augmented_values", "augmented_q", "beta_values", "beta_values_least_squares",
            "beta_q_projected", "beta_q_sampled", "beta_q_sampled_weight"]:
    a, b = list(flat(p[key])), list(flat(f[key]))
    assert len(a) == len(b), key
    scale = max([1.0] + [abs(y) for y in b if y is not None])
    for x, y in zip(a, b):
        assert (x is None) == (y is None), key
        if y is not None: assert abs(x - y) <= 1e-9 * scale, (key, x, y)
for key in ["residual_w_norm", "projection_w_error", "q_residual_w_norm"]:
    assert abs(p[key] - f[key]) <= 1e-9 * max(1.0, abs(f[key])), key
for key in ["modulus", "spectral_radius"]:
    assert abs(p["contraction"][key] - f["contraction"][key]) <= 1e-9, key
assert p["diagnostics"]["modulus_method"] == "power", p["diagnostics"]["modulus_method"]
PY
done
if [ "$slepc" = slepc ]; then
  run -n 2 "$bpql" verify --engine petsc --petsc-modulus slepc "${problem[@]}" --weights uniform \
    --json "$work/slepc.json" >"$work/out" 2>"$work/err" || fail "slepc, 2 ranks: exit $? ($(cat "$work/err"))"
  grep -q "(slepc svd cross, " "$work/out" || fail "slepc, 2 ranks: the report does not name the SVD: $(cat "$work/out")"
  run -n 2 "$bpql" verify --engine petsc "${problem[@]}" --weights uniform --quiet --json "$work/power.json" ||
    fail "power, uniform weights, 2 ranks"
  timeout 120 "$bpql" verify --engine explicit "${problem[@]}" --weights uniform --quiet --json "$work/exact.json" ||
    fail "explicit run"
  python3 - "$work/slepc.json" "$work/power.json" "$work/exact.json" <<'PY' || fail "slepc, 2 ranks: the document"
import json, sys
s, p, e = (json.load(open(x)) for x in sys.argv[1:4])
assert s["diagnostics"]["modulus_method"] == "slepc svd cross", s["diagnostics"]["modulus_method"]
assert e["diagnostics"]["modulus_method"] == "dense"
exact = e["contraction"]["modulus"]
assert abs(s["contraction"]["modulus"] - exact) <= 1e-8 * exact, (s["contraction"]["modulus"], exact)
assert p["contraction"]["modulus"] <= exact * (1 + 1e-10)
assert s["augmented_values"] == p["augmented_values"] and s["beta_values"] == p["beta_values"]
PY
fi
echo "verify --engine petsc under mpiexec: refusals and the 2-rank documents checked (shell, assembled; $slepc)"
