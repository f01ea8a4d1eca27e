#!/usr/bin/env bash
# Hashes of what the built-in scenes write, at 1 and 2 threads: particle files, carpet
# meshes and flood rasters. Two binaries that print the same lines give bit-identical
# results. Usage: scripts/result_hashes.sh [BINARY] [STEPS]
set -euo pipefail
bin=${1:-build/release/rivulet}
steps=${2:-300}
[ -x "$bin" ] || { echo "result_hashes: $bin: not an executable" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# NAME@MODEL: the scene with another fluid model (the flood's answers with dfsph).
for run in cascade canyon flood flood@dfsph rock; do
  scene=${run%@*}
  model=()
  [ "$run" = "$scene" ] || model=(--set "sph.model=\"${run#*@}\"")
  for t in 1 2; do
    out="$work/$scene-$t"
    rm -rf "$out"
    "$bin" run "$scene" --steps "$steps" --threads "$t" --no-render -q --out "$out" "${model[@]}" \
      --set output.interval=0.5 --set output.carpet=ply,obj,vtp >/dev/null
    # Every file but summary.json (it holds wall times) and the run's manifest (it
    # names the same files), in a fixed order.
    (cd "$out" && find . -type f ! -name summary.json ! -name manifest.txt ! -name '*.aux.xml' | LC_ALL=C sort |
      xargs sha256sum) | sha256sum | cut -c1-16 | sed "s/^/$run threads=$t files=$(find "$out" -type f ! -name manifest.txt | wc -l) /"
  done
done
