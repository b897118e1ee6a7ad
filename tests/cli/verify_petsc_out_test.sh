#!/usr/bin/env bash
# `bpql verify --engine petsc --petsc-out DIR` (CTest verify_petsc_out): refusals exit 2 with one
# line and leave DIR empty; a run on 2 ranks leaves exactly the four .petsc files (no
# temporaries), which petsc4py reads back equal to the same run's document
# (tests/cli/petsc_out_check.py; exit 77, skipped, without a 64-bit-index petsc4py).
# usage: verify_petsc_out_test.sh BPQL MPIEXEC CHECK.py [PETSC_DIR]
set -uo pipefail
bpql=$1
mpiexec=$2
check=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# shellcheck source=tests/cli/mpi_run.sh
source "$(dirname "$0")/mpi_run.sh"
fail() { echo "FAIL: $*"; exit 1; }
mkdir "$work/vec"
problem=(--garnet 10,3,2 --seed 3 --delay 3 --alpha 0.2)

refused() {  # expected fragment, command...
  local fragment=$1
  shift
  "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  [ "$rc" -eq 2 ] || fail "$*: exit $rc, not 2 ($(cat "$work/err"))"
  [ "$(wc -l <"$work/err")" -eq 1 ] || fail "$*: stderr is not one line: $(cat "$work/err")"
  grep -q -- "$fragment" "$work/err" || fail "$*: stderr lacks '$fragment': $(cat "$work/err")"
}
refused "--petsc-out: only with --engine petsc" "$bpql" verify "${problem[@]}" --petsc-out "$work/vec"
refused "is not a writable directory" run -n 2 "$bpql" verify --engine petsc "${problem[@]}" --petsc-out "$work/none"
[ -z "$(ls -A "$work/vec")" ] || fail "a refused run wrote into the directory"

run -n 2 "$bpql" verify --engine petsc "${problem[@]}" --quiet --json "$work/doc.json" --petsc-out "$work/vec" \
  2>"$work/err" || fail "2 ranks: exit $? ($(cat "$work/err"))"
[ "$(ls -A "$work/vec" | tr '\n' ' ')" = "augmented_q.petsc augmented_values.petsc stationary.petsc weights.petsc " ] ||
  fail "the directory holds: $(ls -A "$work/vec")"
# Debian's 64-bit-index petsc4py (python3-petsc4py-64-real<version>) is selected by PETSC_DIR:
# the PETSc the build was configured with (its pkg-config prefix, $4).
[ -n "${4:-}" ] && [ -d "$4" ] && export PETSC_DIR=${PETSC_DIR:-$4}
timeout 120 /usr/bin/python3 "$check" "$work/vec" "$work/doc.json"
rc=$?
[ "$rc" -eq 77 ] && exit 77
[ "$rc" -eq 0 ] || fail "petsc4py's vectors differ from the document"
echo "verify --engine petsc --petsc-out: refusals and the 2-rank vectors checked with petsc4py"
