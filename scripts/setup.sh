#!/usr/bin/env bash
# Installs the Debian packages the project builds and tests with; does nothing when all
# are present. Run as root (or with sudo available) on Debian 12.
set -euo pipefail
packages=(
  cmake g++ make pkg-config
  libeigen3-dev libsuitesparse-dev libboost-program-options-dev
  googletest libgtest-dev libbenchmark-dev nlohmann-json3-dev libfmt-dev
  libmujoco-dev gnuplot-nox python3 python3-numpy python3-scipy
  python3-dev pybind11-dev python3-pytest
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "setup: installing ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
