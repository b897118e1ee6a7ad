#!/usr/bin/env bash
# Installs the Python package built in BUILD/python/bpql (default: build) for Debian's
# /usr/bin/python3: into its site-packages (/usr/local/lib/python3.X/dist-packages) as root,
# or into the user's site-packages otherwise. The folder is staged beside the old one and
# swapped in with renames, so an interrupted install leaves the previous package whole.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
python=/usr/bin/python3
[ -f "$build/python/bpql/__init__.py" ] || { echo "install_python: $build/python/bpql is not built" >&2; exit 2; }
if [ "$(id -u)" -eq 0 ]; then
  site=$("$python" -c 'import site; print(site.getsitepackages()[0])')
else
  site=$("$python" -c 'import site; print(site.getusersitepackages())')
fi
mkdir -p "$site"
stage="$site/.bpql.new.$$"
rm -rf "$stage"
mkdir "$stage"
cp "$build"/python/bpql/*.py "$build"/python/bpql/_bpql*.so "$stage"/
cp "$build"/python/bpql/*.pyi "$stage"/ 2>/dev/null || true
if [ -e "$site/bpql" ]; then
  mv "$site/bpql" "$site/.bpql.old.$$"
fi
mv "$stage" "$site/bpql"
rm -rf "$site/.bpql.old.$$"
# The check runs outside the source tree, as a user's notebook would.
(cd / && "$python" -c "import bpql; print('bpql installed for $python in $site/bpql')")
