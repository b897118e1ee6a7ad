#!/usr/bin/env bash
# Installs the Python package `bpql` (and the `bpql` executable beside it) for the python3 on
# PATH, or for the interpreter named by BPQL_PYTHON, with pip from this clone: the same
# `pip install .` a user runs (pyproject.toml). Called by scripts/quickstart.sh.
#  - In a venv, or an interpreter that pip may install into (pyenv, conda, a python.org build):
#    `pip install .`, numpy and scipy from PyPI when missing.
#  - In Debian's own interpreter (marked externally managed, PEP 668): numpy and scipy are
#    Debian's (scripts/setup.sh installs python3-numpy and python3-scipy), and the package alone
#    goes into /usr/local (as root) or the user's site-packages, with --no-deps so that pip
#    changes nothing of Debian's.
# The build folder is build-py/<tag>-<interpreter hash>, kept, so that a second install rebuilds
# only what changed; set CMAKE_CXX_COMPILER_LAUNCHER=ccache to share objects with build/.
set -euo pipefail
cd "$(dirname "$0")/.."
python=${BPQL_PYTHON:-python3}
command -v "$python" >/dev/null || { echo "install_python: no $python on PATH" >&2; exit 2; }
# One line: the interpreter's build key, and whether pip must leave it alone (PEP 668).
read -r key managed < <("$python" - <<'PY'
import hashlib, os, sys, sysconfig
exe = os.path.realpath(sys.executable)
tag = f"{sys.implementation.name}{sys.version_info[0]}{sys.version_info[1]}"
marker = os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED")
in_venv = sys.prefix != sys.base_prefix
print(f"{tag}-{hashlib.sha256(exe.encode()).hexdigest()[:10]}", int(os.path.exists(marker) and not in_venv))
PY
)
args=(-m pip install --disable-pip-version-check --config-settings "build-dir=build-py/$key")
if [ "$managed" = 1 ]; then
  args+=(--break-system-packages --no-deps)
  [ "$(id -u)" -eq 0 ] || args+=(--user)
fi
echo "install_python: $python -m pip install . (build folder build-py/$key)" >&2
"$python" "${args[@]}" .
# pyenv puts a new executable on PATH only after a rehash (its shims); harmless otherwise.
if command -v pyenv >/dev/null; then pyenv rehash || true; fi
# The check runs outside the source tree, as a user's notebook would.
(cd / && "$python" -c "import bpql; print(f'bpql {bpql.__version__} installed for {__import__(\"sys\").executable} in {bpql.__path__[0]}')")
