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
# shellcheck source=tests/cli/mpi_run.sh
source "$(dirname "$0")/mpi_run.sh"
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
expect_refusal 2 "--petsc-modulus must be power or slepc, not 'lanczos'" --petsc-modulus lanczos
if [ "$slepc" = no-slepc ]; then
  expect_refusal 2 "--petsc-modulus slepc: this build has no SLEPc" --petsc-modulus slepc
fi
for ranks in 2 3; do
  expect_refusal "$ranks" "unrecognised option '--bogus'" --bogus
  expect_refusal "$ranks" "petsc, per rank of $ranks" --toy ring --delay 5 --memory-limit 4K --json "$work/none.json"
done
[ ! -e "$work/none.json" ] || fail "a refused run wrote its JSON"
expect_refusal 2 "--petsc-operators must be shell or assembled, not 'dense'" --petsc-operators dense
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

# Ranks that disagree (issue 29): one rank cannot read --mdp, reads a malformed copy, is given
# another --delay or a --memory-limit its share does not fit. Every rank must stop within
# seconds with the same status, and the failing rank's message must be the one line printed.
# The rank that differs is first, middle or last, of 2 and of 3.
printf '%s\n' '{"format": "bpql-mdp/1", "num_states": 2, "num_actions": 2, "discount": 0.9,' \
  '"transitions": [[0,0,0,0.5],[0,0,1,0.5],[0,1,1,1.0],[1,0,0,1.0],[1,1,0,0.25],[1,1,1,0.75]],' \
  '"rewards": [[1.0, 0.0], [0.0, 0.5]]}' >"$work/good.json"
sed 's/0.25\]/0.35]/' "$work/good.json" >"$work/bad.json"  # row (1, 1) sums to 1.1
cat >"$work/rank.sh" <<'SH'
#!/usr/bin/env bash
# The rank named by ODD gets the odd arguments ($ODD_ARGS), every other rank the common ones.
rank=${OMPI_COMM_WORLD_RANK:-${PMIX_RANK:-0}}
bpql=$1; shift
if [ "$rank" = "$ODD" ]; then read -r -a extra <<<"$ODD_ARGS"; else read -r -a extra <<<"$COMMON_ARGS"; fi
exec "$bpql" verify --engine petsc "$@" "${extra[@]}"
SH
disagree() {  # ranks, odd rank, common args, odd args, expected fragment
  local start=$SECONDS
  ODD=$2 COMMON_ARGS=$3 ODD_ARGS=$4 run -n "$1" bash "$work/rank.sh" "$bpql" --quiet >"$work/out" 2>"$work/err"
  local rc=$? took=$((SECONDS - start))
  local what="$1 ranks, rank $2 given '$4'"
  [ "$rc" -eq 2 ] || fail "$what: exit $rc, not 2 ($(cat "$work/err"))"
  [ "$took" -le 30 ] || fail "$what: took $took s"
  [ "$(wc -l <"$work/err")" -eq 1 ] || fail "$what: stderr is not one line: $(cat "$work/err")"
  grep -q -- "$5" "$work/err" || fail "$what: stderr lacks '$5': $(cat "$work/err")"
}
for case in "2 0" "2 1" "3 0" "3 1" "3 2"; do
  read -r ranks odd <<<"$case"
  prefix=""
  [ "$odd" -ne 0 ] && prefix="rank $odd: "
  good="--delay 3 --mdp $work/good.json"
  disagree "$ranks" "$odd" "$good" "--delay 3 --mdp $work/missing.json" "${prefix}$work/missing.json: cannot be read"
  disagree "$ranks" "$odd" "$good" "--delay 3 --mdp $work/bad.json" "${prefix}.*bad.json"
  disagree "$ranks" "$odd" "$good" "$good --memory-limit 1K" "${prefix}request needs about"
  disagree "$ranks" "$odd" "$good" "--delay 4 --mdp $work/good.json" "the MPI ranks were given different requests"
done
# --json is written by rank 0 alone, and checked by it alone: every rank stops with its message.
disagree 3 9 "--delay 3 --mdp $work/good.json --json $work/none/x.json" "" "--json $work/none/x.json: folder $work/none does not exist"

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
