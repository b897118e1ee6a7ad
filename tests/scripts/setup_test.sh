#!/usr/bin/env bash
# scripts/setup.sh (CTest setup_script): the package names it picks for each Debian release, its
# reading of os-release as data, and, on this machine, that every name it would install exists
# in this release's archive and that nothing required is missing after set-up ran.
# usage: setup_test.sh SOURCE_DIR
set -uo pipefail
setup=$1/scripts/setup.sh
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

dry() {  # os-release text -> the dry run's stdout in $work/out, stderr in $work/err
  printf '%s\n' "$1" >"$work/os-release"
  BPQL_OS_RELEASE=$work/os-release BPQL_SETUP_DRY_RUN=1 bash "$setup" >"$work/out" 2>"$work/err" ||
    fail "dry run exited $? for: $1 ($(cat "$work/err"))"
}
expect() {  # release petsc4py-name
  grep -qx "release: $1" "$work/out" || fail "expected release $1, got: $(head -n 1 "$work/out")"
  grep -q "^optional: .* $2 python3-petsc4py\$" "$work/out" || fail "release $1: expected $2 among: $(grep '^optional' "$work/out")"
}

dry 'PRETTY_NAME="Debian GNU/Linux 12 (bookworm)"
VERSION_ID="12"
VERSION_CODENAME=bookworm'
expect bookworm python3-petsc4py-64-real3.18
[ -s "$work/err" ] && fail "bookworm: unexpected warning: $(cat "$work/err")"
dry 'VERSION_CODENAME="trixie"'
expect trixie python3-petsc4py-64-real3.22
dry "VERSION_CODENAME='forky'"
expect forky python3-petsc4py-64-real
grep -q "neither Debian 12 (bookworm) nor 13 (trixie)" "$work/err" || fail "an unknown release gives no warning"
# os-release is data: a line built to run a command is neither run nor taken as a release.
dry "VERSION_CODENAME=\$(touch $work/ran)
VERSION_CODENAME2=\`touch $work/ran\`"
[ -e "$work/ran" ] && fail "setup.sh ran a command from os-release"
expect unknown python3-petsc4py-64-real
BPQL_OS_RELEASE=$work/none BPQL_SETUP_DRY_RUN=1 bash "$setup" >"$work/out" 2>/dev/null || fail "no os-release: exit $?"
expect unknown python3-petsc4py-64-real

# This machine: the names of its own release exist in its archive (a package renamed in a new
# release fails here, not in a user's apt-get), and set-up left nothing required missing.
BPQL_SETUP_DRY_RUN=1 bash "$setup" >"$work/out" 2>/dev/null || fail "dry run on this machine: exit $?"
release=$(sed -n 's/^release: //p' "$work/out")
read -r -a names <<<"$(sed -n 's/^\(required\|optional\): //p' "$work/out" | tr '\n' ' ')"
apt-cache policy "${names[@]}" >"$work/policy" 2>/dev/null
for name in "${names[@]}"; do
  # apt-cache policy has a "name:" block with a candidate for every package the archive has.
  candidate=$(sed -n "/^$name:\$/,/^[^ ]/s/^  Candidate: //p" "$work/policy" | head -n 1)
  [ -n "$candidate" ] && [ "$candidate" != "(none)" ] || fail "$release: no package $name in this machine's archive"
done
read -r -a required <<<"$(sed -n 's/^required: //p' "$work/out")"
for name in "${required[@]}"; do
  dpkg-query -W -f='${Status}' "$name" 2>/dev/null | grep -q "install ok installed" || fail "$release: $name is required and not installed"
done
echo "setup.sh: names for bookworm, trixie and others; os-release read as data; $release's ${#required[@]} required packages installed"
