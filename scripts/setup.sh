#!/usr/bin/env bash
# Installs the Debian packages rivulet needs, if any are missing.
# As root it runs apt-get; otherwise it prints the exact command to run.
# Usage: scripts/setup.sh [EXTRA_PACKAGE ...]  (scripts/fuzz.sh adds clang's).
set -euo pipefail
packages=(
  build-essential cmake pkg-config python3
  libgtest-dev libgmock-dev libbenchmark-dev
  libtomlplusplus-dev libcli11-dev libfmt-dev nlohmann-json3-dev
  libgdal-dev gdal-bin libncarg-data
  libcairo2-dev libpango1.0-dev fonts-dejavu-core python3-vtk9
  python3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest python3-matplotlib
  libegl-dev libopengl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri
  ffmpeg libglfw3-dev libimgui-dev libstb-dev xvfb xauth
  "$@"
)
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
cmd="apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "rivulet: missing Debian packages: ${missing[*]}" >&2
  echo "rivulet: run as root:  apt-get update && $cmd" >&2
  exit 2
fi
echo "rivulet: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq || true
$cmd
