#!/usr/bin/env bash
# Installs every Debian package cathflow needs to build, test and benchmark.
# This is the only list of them. Idempotent: packages already present are skipped by apt.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config git clang-format
  libtbb-dev
  libcgal-dev libgmp-dev libmpfr-dev libboost-dev libeigen3-dev
  libopencv-dev
  libglfw3-dev libgl-dev libegl-dev libimgui-dev
  nlohmann-json3-dev
  catch2
  libcli11-dev
  libdcmtk-dev dcmtk
  libnifti2-dev zlib1g-dev
  libopenigtlink-dev
  libspdlog-dev libfmt-dev
  dcm2niix
  python3-vtk9 python3-skimage python3-numpy
  xvfb xauth
  clang-14 libclang-rt-14-dev
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
