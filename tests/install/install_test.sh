#!/usr/bin/env bash
# The installed tree serves other projects: `cmake --install` into a fresh prefix, then
# examples/cpp built against it with find_package(rivulet) and, separately, with
# pkg-config; both programs step a built-in scene and write a particle file that VTK's
# format names. Usage: install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
BUILD=${1:?usage: install_test.sh BUILD_DIR SOURCE_DIR}
SRC=${2:?usage: install_test.sh BUILD_DIR SOURCE_DIR}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cmake --install "$BUILD" --prefix "$T/prefix" >"$T/install.log"
for f in lib/librivulet.a lib/cmake/rivulet/rivuletConfig.cmake lib/cmake/rivulet/rivuletTargets.cmake \
         lib/pkgconfig/rivulet.pc include/rivulet/rivulet.h include/rivulet/simulation.h bin/rivulet; do
  [ -e "$T/prefix/$f" ] || { echo "FAIL: the install lacks $f"; exit 1; }
done
# find_package(rivulet): rivulet::rivulet.
cmake -S "$SRC/examples/cpp" -B "$T/cmake_build" -DCMAKE_PREFIX_PATH="$T/prefix" -DCMAKE_BUILD_TYPE=Release >"$T/cfg.log" 2>&1 ||
  { cat "$T/cfg.log"; echo "FAIL: find_package(rivulet)"; exit 1; }
cmake --build "$T/cmake_build" >"$T/build.log" 2>&1 || { tail -20 "$T/build.log"; echo "FAIL: building against rivulet::rivulet"; exit 1; }
# pkg-config.
PKG_CONFIG_PATH="$T/prefix/lib/pkgconfig" pkg-config --exists rivulet || { echo "FAIL: pkg-config finds no rivulet"; exit 1; }
g++ -std=c++20 -O1 "$SRC/examples/cpp/main.cpp" -o "$T/pc_example" \
  $(PKG_CONFIG_PATH="$T/prefix/lib/pkgconfig" pkg-config --cflags --libs rivulet) || { echo "FAIL: building with pkg-config"; exit 1; }
for exe in "$T/cmake_build/river_example" "$T/pc_example"; do
  out=$(cd "$T" && "$exe" rock 40 "$T/p.vtp")
  echo "$out"
  echo "$out" | grep -Eq '^rock \(rivulet [0-9.]+, commit [^)]+\): 40 steps, t = [0-9.]+ s, [1-9][0-9]* particles' ||
    { echo "FAIL: $exe: unexpected output"; exit 1; }
  head -c 200 "$T/p.vtp" | grep -q '<VTKFile type="PolyData"' || { echo "FAIL: $exe wrote no VTK file"; exit 1; }
  rm -f "$T/p.vtp"
done
echo "ok: installed, found by find_package and pkg-config, both programs ran"
