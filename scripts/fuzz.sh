#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ (preset fuzz: clang, ASan, UBSan with
# float-cast-overflow, in build/fuzz) and runs each one, starting from the committed
# corpus in fuzz/corpus/NAME. Exits non-zero on the first finding: a crash, a sanitizer
# report, an exception other than UserError, a leak, an input slower than 10 s
# (a hang) or one taking more than 2 GB. A finding's input is written to
# build/fuzz/artifacts/; replay it with build/fuzz/fuzz/fuzz_NAME FILE.
#
# Usage: scripts/fuzz.sh [--seconds S | --runs N | --replay | --merge] [--timeout S] [NAME ...]
#   --seconds S  fuzz each harness for S seconds (default 20)
#   --runs N     fuzz each harness for N executions (-runs=N)
#   --replay     only run the committed corpus through each harness (what `make test` does)
#   --merge      fuzz as given, then add the inputs that reach new code to fuzz/corpus/NAME
#   --timeout S  an input running longer than S seconds of wall time is a hang (default
#                10; on a machine busy with other work a fuzzer starved of the CPU can
#                pass 10 s on an input that takes 0.3 s alone)
#   NAME         scene, places, raster (default: all three)
# The inputs a run finds stay in build/fuzz/corpus/NAME and seed the next run.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=(-max_total_time=20)
merge=0
timeout=10
names=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) mode=(-max_total_time="$2"); shift 2 ;;
    --runs) mode=(-runs="$2"); shift 2 ;;
    --replay) mode=(-runs=0); shift ;;
    --merge) merge=1; shift ;;
    --timeout) timeout=$2; shift 2 ;;
    scene | places | raster) names+=("$1"); shift ;;
    *) echo "fuzz.sh: unknown argument '$1' (see the usage at the top of scripts/fuzz.sh)" >&2; exit 2 ;;
  esac
done
[ ${#names[@]} -gt 0 ] || names=(scene places raster)

# clang and its libFuzzer runtime, from Debian, as scripts/setup.sh installs the rest.
./scripts/setup.sh clang libclang-rt-14-dev
build=build/fuzz
nice -n 10 cmake --preset fuzz -DRIVULET_WERROR="${RIVULET_WERROR:-OFF}" >/dev/null
nice -n 10 cmake --build "$build" --target fuzzers -j "${JOBS:-1}"

mkdir -p "$build/artifacts"
for name in "${names[@]}"; do
  seeds=fuzz/corpus/$name
  dict=()
  [ -f "fuzz/$name.dict" ] && dict=(-dict="fuzz/$name.dict")
  # The raster harness: GDAL may ask for gigabytes for a header's claims (a strip of
  # 7 GB), which libFuzzer's malloc limit (the 2 GB RSS limit) would report; rivulet's
  # own allocations there are bounded by the harness (2^22 samples), and past 2 GB of
  # touched memory the RSS limit still stops the run.
  limits=(-rss_limit_mb=2048)
  [ "$name" = raster ] && limits+=(-malloc_limit_mb=1048576)
  args=(-timeout="$timeout" "${limits[@]}" -print_final_stats=1 "${dict[@]}"
        -artifact_prefix="$build/artifacts/$name-")
  log=$build/fuzz_$name.log
  if [ "${mode[0]}" = -runs=0 ]; then
    echo "fuzz.sh: $name: replaying the $(ls "$seeds" | wc -l) inputs of $seeds"
    if ! nice -n 10 "$build/fuzz/fuzz_$name" "${args[@]}" -runs=0 "$seeds" >"$log" 2>&1; then
      tail -n 60 "$log" >&2
      echo "fuzz.sh: $name: FINDING replaying $seeds (log $log)" >&2
      exit 1
    fi
    continue
  fi
  work=$build/corpus/$name
  mkdir -p "$work"
  echo "fuzz.sh: $name: ${mode[*]}, corpus $work + $seeds"
  if ! nice -n 10 "$build/fuzz/fuzz_$name" "${args[@]}" "${mode[@]}" "$work" "$seeds" >"$log" 2>&1; then
    tail -n 60 "$log" >&2
    echo "fuzz.sh: $name: FINDING (log $log, input in $build/artifacts/)" >&2
    exit 1
  fi
  grep -E '^stat::(number_of_executed_units|average_exec_per_sec|peak_rss_mb)' "$log" | sed "s/^/fuzz.sh: $name: /"
  if [ "$merge" = 1 ]; then
    nice -n 10 "$build/fuzz/fuzz_$name" "${args[@]}" -merge=1 "$seeds" "$work" 2>&1 | grep -E '^MERGE-OUTER: [0-9]+ new files' || true
  fi
done
echo "fuzz.sh: no findings"
