#!/usr/bin/env bash
# The Python suite's environments, as users get them (issue 28): for each interpreter, a fresh
# venv with the `bpql` package installed by pip from this clone, never the build tree.
#   python_envs.sh list BUILD    prints the NAME=PYTHON list that CMake takes
#                                (BPQL_PYTHON_TEST_INTERPRETERS), one venv per interpreter
#   python_envs.sh make BUILD    builds and installs them
# The interpreters:
#   path    the python3 on PATH: `pip wheel .` builds a wheel, which is installed with the
#           test, gymnasium, mujoco, tensorboard and rliable extras into a fresh venv (numpy,
#           scipy, pytest, mypy, gymnasium, mujoco, tensorboard, rliable from PyPI;
#           bpql-test-extras in the venv names gymnasium, mujoco, tensorboard and rliable, so
#           that their tests must run, not be skipped);
#   debian  Debian's /usr/bin/python3 (also where it is the python3 on PATH): a fresh venv that
#           sees Debian's packages (python3-numpy, -scipy, -pytest, -petsc4py; Debian 12's are
#           the lower bounds pyproject.toml declares), and `pip install .` straight into it (or,
#           where it is the python3 on PATH, the wheel already built for it); without Gymnasium,
#           so that the suite also checks that everything works without it.
# Set CMAKE_CXX_COMPILER_LAUNCHER=ccache to reuse the objects of BUILD (scripts/test.sh does).
set -euo pipefail
mode=$1
build=$(mkdir -p "$2" && cd "$2" && pwd)
cd "$(dirname "$0")/.."
root=$(pwd)

interpreters=()
path_python=$(command -v python3 || true)
[ -n "$path_python" ] && interpreters+=("path=$path_python")
# Also where it is the python3 on PATH: the two venvs differ in their stack (PyPI's or Debian's).
[ -x /usr/bin/python3 ] && interpreters+=("debian=/usr/bin/python3")
[ ${#interpreters[@]} -gt 0 ] || { echo "python_envs: no python3" >&2; exit 2; }

case $mode in
  list)
    out=()
    for pair in "${interpreters[@]}"; do out+=("${pair%%=*}=$build/venvs/${pair%%=*}/bin/python"); done
    (IFS=';'; echo "${out[*]}")
    ;;
  make)
    for pair in "${interpreters[@]}"; do
      name=${pair%%=*} python=${pair#*=}
      venv=$build/venvs/$name
      rm -rf "$venv"
      echo "python_envs: $name ($python, $("$python" -c 'import platform; print(platform.python_version())'))"
      pip_flags=(--disable-pip-version-check -q)
      if [ "$name" = debian ]; then
        "$python" -m venv --system-site-packages "$venv"
        same=$(find "$build/wheelhouse/path" -name 'bpql-*.whl' 2>/dev/null | head -n 1)
        if [ -n "$same" ] && [ "$(realpath "$python")" = "$(realpath "$path_python")" ]; then
          # Debian's python3 is the one on PATH (a plain Debian machine): its wheel is built
          # already; the venv differs by its stack alone.
          "$venv/bin/python" -m pip install "${pip_flags[@]}" "$same[test]"
        else
          "$venv/bin/python" -m pip install "${pip_flags[@]}" --config-settings "build-dir=$build/py-build/$name" "$root[test]"
        fi
      else
        wheels=$build/wheelhouse/$name
        rm -rf "$wheels"
        "$python" -m pip wheel "${pip_flags[@]}" --no-deps -w "$wheels" --config-settings "build-dir=$build/py-build/$name" "$root"
        wheel=$(find "$wheels" -name 'bpql-*.whl')
        [ "$(echo "$wheel" | wc -l)" -eq 1 ] || { echo "python_envs: expected one wheel in $wheels" >&2; exit 1; }
        "$python" -m venv "$venv"
        # With Gymnasium (its wrappers' and registration's tests); the debian venv runs without it.
        "$venv/bin/python" -m pip install "${pip_flags[@]}" "$wheel[test,gymnasium,mujoco,tensorboard,rliable]"
        echo gymnasium mujoco tensorboard rliable >"$venv/bpql-test-extras"
      fi
      (cd / && "$venv/bin/python" -c 'import bpql, sys; print(f"  bpql {bpql.__version__} in {bpql.__path__[0]}")')
      "$venv/bin/bpql" --version | sed 's/^/  /'
    done
    ;;
  *) echo "python_envs: unknown mode $mode (list or make)" >&2; exit 2 ;;
esac
