#!/usr/bin/env bash
# Installs the Debian packages the project builds and tests with, on Debian 12 (bookworm) or
# Debian 13 (trixie); does nothing when all are present. Run as root (or with sudo available).
# The C++ libraries come from Debian; Python packages come from PyPI into the interpreter that
# runs pip (pyproject.toml; scripts/quickstart.sh and scripts/test.sh do that part).
#   BPQL_SETUP_DRY_RUN=1  print the release and the package lists, install nothing
#   BPQL_OS_RELEASE=FILE  read the release from FILE instead of /etc/os-release (tests)
set -euo pipefail

# The release decides the names that differ between releases (docs/install.md lists them).
# os-release is read as data (its VERSION_CODENAME line), never sourced: it is not ours.
os_release=${BPQL_OS_RELEASE:-/etc/os-release}
release=unknown
if [ -r "$os_release" ]; then
  release=$(sed -n 's/^VERSION_CODENAME=["'"'"']\{0,1\}\([a-z0-9]*\).*/\1/p' "$os_release" | head -n 1)
  release=${release:-unknown}
fi
case $release in
  bookworm) petsc4py=python3-petsc4py-64-real3.18 ;;   # Debian 12: PETSc 3.18, MuJoCo 2.2.2, Python 3.11
  trixie)   petsc4py=python3-petsc4py-64-real3.22 ;;   # Debian 13: PETSc 3.22, MuJoCo 2.2.2, Python 3.13
  *)
    echo "setup: release '$release' is neither Debian 12 (bookworm) nor 13 (trixie); trying the release-neutral names" >&2
    petsc4py=python3-petsc4py-64-real ;;
esac

# Required: what `cmake` needs to configure and build the libraries, the CLI, the tests and the
# Python module (libgl-dev and libopengl-dev: MuJoCo's CMake package asks for OpenGL, and
# Debian 13's libmujoco-dev no longer brings it), and what the test suite runs (python3-venv and python3-pip: the Python suite
# installs the wheel into fresh venvs of the python3 on PATH and of Debian's /usr/bin/python3).
packages=(
  cmake g++ make ninja-build ccache pkg-config git
  libeigen3-dev libsuitesparse-dev libboost-program-options-dev
  googletest libgtest-dev libbenchmark-dev nlohmann-json3-dev libfmt-dev
  libmujoco-dev libgl-dev libopengl-dev gnuplot-nox
  python3 python3-dev python3-venv python3-pip python3-numpy python3-scipy python3-pytest pybind11-dev
)
# Optional: the distributed verify engine (`bpql verify --engine petsc`, BPQL_PETSC=AUTO builds
# it when these are present) and the 64-bit petsc4py its tests read files back with
# (python3-petsc4py holds the .pth that puts the PETSC_DIR's petsc4py on sys.path). Without
# them the engine and its tests are left out of the build, and set-up does not fail.
optional=(libpetsc64-real-dev libslepc64-real-dev libopenmpi-dev openmpi-bin "$petsc4py" python3-petsc4py)

missing() {  # the arguments that are not installed
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}
mapfile -t missing_required < <(missing "${packages[@]}")
mapfile -t missing_optional < <(missing "${optional[@]}")

if [ "${BPQL_SETUP_DRY_RUN:-0}" = 1 ]; then
  echo "release: $release"
  echo "required: ${packages[*]}"
  echo "optional: ${optional[*]}"
  echo "missing: ${missing_required[*]} ${missing_optional[*]}"
  exit 0
fi

sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
updated=no
update() { [ "$updated" = yes ] || { "${sudo_cmd[@]}" apt-get update -qq && updated=yes; }; }
if [ ${#missing_required[@]} -gt 0 ]; then
  echo "setup ($release): installing ${missing_required[*]}"
  update
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing_required[@]}"
fi
if [ ${#missing_optional[@]} -gt 0 ]; then
  echo "setup ($release): installing the optional ${missing_optional[*]} (the petsc verify engine)"
  { update && "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing_optional[@]}"; } ||
    echo "setup: the optional PETSc/MPI packages did not install: the petsc verify engine is left out of the build"
fi
