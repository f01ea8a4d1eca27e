#!/usr/bin/env bash
# The command-line contract: exit statuses, messages, and the files a run writes
# (or, on bad input, does not write). Usage: cli_test.sh PATH/TO/rivulet
set -uo pipefail
BIN=${1:?usage: cli_test.sh PATH/TO/rivulet}
BIN=$(cd "$(dirname "$BIN")" && pwd)/$(basename "$BIN")  # absolute: some checks run from other directories
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fails=0
pass() { printf 'ok   %s\n' "$1"; }
fail() { printf 'FAIL %s\n' "$1"; fails=$((fails + 1)); }

# expect_error NAME STATUS PATTERN -- ARGS: runs rivulet ARGS with --out $T/NAME,
# wants exit STATUS, a message matching PATTERN on stderr, and nothing under the
# output directory.
expect_error() {
  local name=$1 want=$2 pattern=$3
  shift 4
  local out="$T/out_$name"
  "$BIN" "$@" --out "$out" -q >"$T/$name.stdout" 2>"$T/$name.stderr"
  local rc=$?
  local msg
  msg=$(cat "$T/$name.stderr")
  if [ "$rc" -ne "$want" ]; then
    fail "$name: exit $rc, expected $want ($msg)"
  elif ! grep -Eq -- "$pattern" "$T/$name.stderr"; then
    fail "$name: message '$msg' does not match '$pattern'"
  elif ! grep -q '^rivulet: error: ' "$T/$name.stderr"; then
    fail "$name: message '$msg' lacks the 'rivulet: error: ' prefix"
  elif [ -e "$out" ] && [ -n "$(find "$out" -mindepth 1 -print -quit)" ]; then
    fail "$name: left files behind: $(find "$out" -type f | head -3 | tr '\n' ' ')"
  else
    pass "$name: exit $rc: $msg"
  fi
}

scene() {  # scene FILE BODY...: a small plane scene with extra TOML appended
  local f=$1
  shift
  {
    printf 'name = "t"\n[terrain]\ngenerator = "plane"\nsize = [10.0, 10.0]\ncells = [21, 21]\n'
    printf '[sim]\nduration = 0.2\ndt = 0.005\n'
    printf '%s\n' "$@"
  } >"$f"
}

# --- bad input -------------------------------------------------------------
expect_error missing_scene 2 'nope\.toml.*(no such|not found|cannot open|does not exist)' -- run "$T/nope.toml"
expect_error unknown_builtin 2 "no-such-scene" -- run no-such-scene

scene "$T/unknown_key.toml" '[sph]' 'viscosty = 1.0'
expect_error unknown_key 2 'unknown_key\.toml:10.*viscosty' -- run "$T/unknown_key.toml"

scene "$T/wrong_type.toml" '[sph]' 'h = "big"'
expect_error wrong_type 2 'wrong_type\.toml:10.*sph\.h' -- run "$T/wrong_type.toml"

scene "$T/radius.toml" '[[springs]]' 'position = [5.0, 5.0]' 'rate = 10.0' 'radius = [0.3, 0.2]'
expect_error r_min_gt_r_max 2 'radius\.toml:12.*radius' -- run "$T/radius.toml"

scene "$T/rate.toml" '[[springs]]' 'position = [5.0, 5.0]' 'rate = -5.0'
expect_error negative_rate 2 'rate\.toml:11.*rate' -- run "$T/rate.toml"

expect_error bad_set 2 '--set.*sph\.h' -- run cascade --set sph.h=-1
expect_error bad_set_key 2 'sph\.nothing' -- run cascade --set sph.nothing=1

scene "$T/noraster.toml"
sed -i 's|^generator = "plane"|raster = "missing.tif"|; /^size = /d; /^cells = /d' "$T/noraster.toml"
expect_error missing_raster 2 'missing\.tif' -- run "$T/noraster.toml"

printf 'this is not a raster\n' >"$T/garbage.tif"
sed 's|missing\.tif|garbage.tif|' "$T/noraster.toml" >"$T/garbage.toml"
expect_error unreadable_raster 2 'garbage\.tif' -- run "$T/garbage.toml"

# A float32 raster (ESRI .bil with its .hdr) of ones with one NaN height that is
# not declared as nodata.
for k in $(seq 12); do
  if [ "$k" -eq 6 ]; then printf '\x00\x00\xc0\x7f'; else printf '\x00\x00\x80\x3f'; fi
done >"$T/nan.bil"
printf 'NROWS 3\nNCOLS 4\nNBITS 32\nPIXELTYPE FLOAT\nBYTEORDER I\nLAYOUT BIL\nULXMAP 5\nULYMAP 25\nXDIM 10\nYDIM 10\n' >"$T/nan.hdr"
if "$BIN" info "$T/nan.bil" 2>&1 | grep -q 'NaN samples: 1'; then pass "info counts NaN heights"; else fail "info does not count the NaN height"; fi
sed 's|missing\.tif|nan.bil|' "$T/noraster.toml" >"$T/nan.toml"
# NaN heights not declared nodata are nodata, with a warning that says where.
"$BIN" run "$T/nan.toml" --out "$T/nan_run" -q >/dev/null 2>"$T/nan_run.err"
rc=$?
if [ $rc -eq 0 ] && grep -q 'warning: .*nan\.bil: 1 NaN height(s) (first at column 1, row 1), not declared nodata, taken as nodata (terrain.nodata = "wall")' "$T/nan_run.err"; then
  pass "NaN heights become nodata with a warning: $(cat "$T/nan_run.err")"
else
  fail "NaN heights: exit $rc: $(cat "$T/nan_run.err")"
fi
# An ESRI ASCII grid of integer heights with one "nan": GDAL alone reads it as 0.
printf 'ncols 4\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 10\n1 1 1 1\n1 nan 1 1\n1 1 1 1\n' >"$T/nan.asc"
sed 's|missing\.tif|nan.asc|' "$T/noraster.toml" >"$T/nanasc.toml"
"$BIN" run "$T/nanasc.toml" --out "$T/nanasc_run" -q >/dev/null 2>"$T/nanasc_run.err"
rc=$?
if [ $rc -eq 0 ] && grep -q 'nan\.asc: 1 NaN height(s) (first at column 1, row 1)' "$T/nanasc_run.err"; then
  pass "an integer ASCII grid's nan is nodata with a warning, not 0"
else
  fail "integer ASCII grid with nan: exit $rc: $(cat "$T/nanasc_run.err")"
fi
# A FIFO as the raster would block GDAL's open; /dev/zero as the places file would
# be read until memory runs out.
mkfifo "$T/fifo.tif"
sed 's|missing\.tif|fifo.tif|' "$T/noraster.toml" >"$T/fifo.toml"
expect_error raster_fifo 2 'fifo\.tif: is not a regular file' -- run "$T/fifo.toml"
scene "$T/zero.toml" '[flood]' 'places_file = "/dev/zero"'
expect_error places_dev_zero 2 '/dev/zero: is not a regular file' -- run "$T/zero.toml"
# Sources asking for more particles than memory holds are refused up front (they ran
# for a minute to bad_alloc or the OOM killer).
scene "$T/hugehg.toml" '[sph]' 'h = 0.5' '[[hydrographs]]' 'point = [5.0, 5.0]' 'radius = 0.1' \
  'table = [[0.0, 1000.0], [1000.0, 1000.0]]'
expect_error hydrograph_huge 2 'hydrographs\[0\]\.table: delivers 1000000 m\^3, about .* particles' -- run "$T/hugehg.toml"
scene "$T/hugeres.toml" '[[dams]]' 'line = [[3.0, 3.0], [7.0, 3.0], [7.0, 7.0], [3.0, 7.0], [3.0, 3.0]]' \
  'crest = 2.0' 'water_level = 1.0' 'reservoir = [5.0, 5.0]' 'radius = 0.1' 'max_particles = 1000000000000'
expect_error reservoir_cap_huge 2 'dams\[0\]\.max_particles: expected a count in \[1, ' -- run "$T/hugeres.toml"
# A NUL in a path would open the file named by the part before it.
printf 'name = "t"\n[terrain]\nraster = "nan.asc\\u0000.tif"\n' >"$T/nul.toml"
expect_error nul_in_raster_path 2 'nul\.toml:3: terrain\.raster: expected a string without NUL' -- run "$T/nul.toml"

# Flood scenario inputs.
scene "$T/poly.toml" '[[places]]' 'name = "town"' 'polygon = [[1.0, 1.0], [4.0, 1.0], [4.0, 4.0], [1.0, 4.0]]'
expect_error polygon_not_closed 2 'poly\.toml:11: places\[0\]\.polygon: the polygon .town. is not closed' -- run "$T/poly.toml"
scene "$T/hydro.toml" '[sph]' 'h = 0.8' '[[hydrographs]]' 'point = [5.0, 5.0]' 'radius = 0.3' \
  'table = [[0.0, 1.0], [10.0, 2.0], [5.0, 0.0]]'
expect_error hydrograph_backwards 2 'hydro\.toml:14: hydrographs\[0\]\.table: time goes backwards at row 2' -- run "$T/hydro.toml"
printf '{"type": "FeatureCollection",\n "features": [\n  {"type": }\n]}\n' >"$T/broken.geojson"
scene "$T/gj.toml" '[flood]' 'places_file = "broken.geojson"'
expect_error geojson_parse 2 'broken\.geojson:3: not valid GeoJSON' -- run "$T/gj.toml"
scene "$T/far.toml" '[[places]]' 'name = "far"' 'point = [50.0, 5.0]'
expect_error place_outside 2 "far\.toml:11: places\[0\]\.point: place 'far' lies outside the terrain" -- run "$T/far.toml"
printf '{"type": "Feature", "properties": {"name": "far"}, "geometry": {"type": "Point", "coordinates": [5.0, 50.0]}}\n' \
  >"$T/far.geojson"
scene "$T/gjfar.toml" '[flood]' 'places_file = "far.geojson"' 'places_coords = "world"'
expect_error geojson_place_outside 2 "far\.geojson: feature 0 .*lies outside the terrain" -- run "$T/gjfar.toml"

scene "$T/big.toml" '[sph]' 'h = 0.8' '[[dams]]' 'line = [[0.0, 5.0], [10.0, 5.0]]' 'crest = 9.0' \
  'water_level = 8.0' 'reservoir = [5.0, 8.0]' 'radius = 0.1' 'max_particles = 1000'
expect_error reservoir_too_big 2 "reservoir of 'dam0' needs more than 1000 particles" -- run "$T/big.toml"
expect_error bad_steps 2 'steps' -- run cascade --steps abc
expect_error bad_option 2 'frobnicate' -- run cascade --frobnicate

# Values out of range, each named with what is expected.
expect_error threads_too_many 2 '--threads: expected a thread count in \[0, 4096\]' -- run cascade --threads 100000
expect_error steps_negative 2 '--steps: expected a number of steps >= 0' -- run cascade --steps -5
for d in nan -3 inf; do
  expect_error "duration_$d" 2 '--duration: expected a finite duration >= 0 s' -- run cascade --duration "$d"
done
expect_error output_interval_tiny 2 'output\.interval: expected an interval >= 1e-06 s' -- run cascade --set output.interval=1e-12
expect_error flood_interval_tiny 2 'flood\.interval: expected an interval >= 1e-06 s' -- run flood --set flood.interval=1e-300
expect_error gauge_interval_tiny 2 'flood\.gauge_interval: expected an interval >= 1e-06 s' -- \
  run flood --set flood.gauge_interval=1e-300
expect_error spring_rate_huge 2 'springs\[0\]\.rate: expected a rate in \[0, 1e\+07\] particles/s' -- \
  run cascade --set 'springs[0].rate=1e300'
expect_error set_index_huge 2 'index 99999999999999999999999 is not in the array' -- \
  run cascade --set springs.99999999999999999999999.rate=1
expect_error name_escapes_out 2 'name: expected a name usable as a file name' -- run cascade --set 'name="../../x"'
expect_error bad_on_instability 2 'sim\.on_instability: expected "stop" or "remove"' -- \
  run cascade --set 'sim.on_instability="maybe"'

"$BIN" info "$T/garbage.tif" >/dev/null 2>"$T/info.err"
rc=$?
if [ $rc -eq 2 ] && grep -q 'garbage\.tif' "$T/info.err"; then pass "info on a non-raster: exit 2"; else fail "info on a non-raster: exit $rc $(cat "$T/info.err")"; fi

# --- good input ------------------------------------------------------------
if "$BIN" scenes >"$T/scenes.txt" 2>&1 && grep -q '^cascade' "$T/scenes.txt" && grep -q '^canyon' "$T/scenes.txt"; then
  pass "scenes lists cascade and canyon"
else
  fail "scenes: $(cat "$T/scenes.txt")"
fi

if "$BIN" --help >"$T/help.txt" 2>&1 && grep -q run "$T/help.txt" && grep -q info "$T/help.txt"; then pass "--help"; else fail "--help: $(cat "$T/help.txt")"; fi

TRIN=/usr/share/ncarg/data/cdf/trinidad.nc
if [ -r "$TRIN" ]; then
  if "$BIN" info "$TRIN" >"$T/info.txt" 2>&1 && grep -q '2401 x 1201' "$T/info.txt" && grep -q 'netCDF' "$T/info.txt"; then
    pass "info trinidad.nc"
  else
    fail "info trinidad.nc: $(cat "$T/info.txt")"
  fi
fi

scene "$T/good.toml" '[[springs]]' 'position = [5.0, 7.0]' 'rate = 400.0' 'radius = [0.1, 0.15]' '[output]' 'interval = 0.1'
out="$T/good"
if "$BIN" run "$T/good.toml" --out "$out" --threads 2 --seed 5 -q --set sph.viscosity=2.0 >"$T/good.txt" 2>&1; then
  s="$out/summary.json"
  ok=1
  for key in version scene seed threads steps sim_time_s dt_s wall_s steps_per_s particles emitted alive absorbed left_domain frozen max_alive volume_m3 below_terrain nan_particles timing_ms peak_rss_mb; do
    grep -q "\"$key\"" "$s" || { fail "summary.json lacks \"$key\""; ok=0; }
  done
  grep -q '"seed": 5' "$s" || { fail "summary.json seed is not 5"; ok=0; }
  grep -q '"threads": 2' "$s" || { fail "summary.json threads is not 2"; ok=0; }
  grep -q '"steps": 40' "$s" || { fail "summary.json steps is not 40 (0.2 s / 0.005 s)"; ok=0; }
  num() { grep -o "\"$1\": [0-9]*" "$s" | head -1 | grep -o '[0-9]*$'; }
  e=$(num emitted) a=$(num alive) b=$(num absorbed) l=$(num left_domain)
  [ "$e" -gt 0 ] && [ "$e" -eq $((a + b + l)) ] || { fail "invariant: emitted $e alive $a absorbed $b left $l"; ok=0; }
  [ "$(num below_terrain)" = 0 ] || { fail "below_terrain is not 0"; ok=0; }
  nvtp=$(find "$out/particles" -name '*.vtp' | wc -l)
  [ "$nvtp" -ge 2 ] || { fail "expected at least 2 particle files, found $nvtp"; ok=0; }
  grep -q '<VTKFile type="PolyData"' "$out/particles/000040.vtp" || { fail "000040.vtp is not VTK PolyData"; ok=0; }
  for arr in velocity radius density pressure flags; do
    grep -q "Name=\"$arr\"" "$out/particles/000040.vtp" || { fail "vtp lacks array $arr"; ok=0; }
  done
  grep -q 'particles/000040.vtp' "$out/particles.pvd" || { fail "particles.pvd does not list the last file"; ok=0; }
  [ -z "$(find "$out" -name '*.tmp*')" ] || { fail "temporary files left in $out"; ok=0; }
  [ $ok -eq 1 ] && pass "run writes summary.json, .vtp files and particles.pvd"
else
  fail "good run failed: $(cat "$T/good.txt")"
fi

# --steps wins over the scene duration; a second run with the same seed is identical.
"$BIN" run "$T/good.toml" --out "$T/r1" --steps 25 -q >/dev/null 2>&1 &&
  "$BIN" run "$T/good.toml" --out "$T/r2" --steps 25 -q >/dev/null 2>&1
if grep -q '"steps": 25' "$T/r1/summary.json" && cmp -s "$T/r1/particles/000025.vtp" "$T/r2/particles/000025.vtp"; then
  pass "--steps and a repeated run give identical particle files"
else
  fail "--steps 25 or repeated run differ"
fi

# The step benchmark on a small scene: a table and a CSV with one row per thread count.
if "$BIN" bench step --scenes "$T/good.toml" --threads 1,2 --steps 6 --repeats 2 --csv "$T/bench.csv" >"$T/bench.txt" 2>&1 &&
  [ "$(wc -l <"$T/bench.csv")" -eq 3 ] && head -1 "$T/bench.csv" | grep -q '^scene,threads,particles,steps_per_s' &&
  grep -q 'speed-up 1 -> 2 threads' "$T/bench.txt"; then
  pass "bench step writes its table and CSV"
else
  fail "bench step: $(cat "$T/bench.txt") $(cat "$T/bench.csv" 2>/dev/null)"
fi

# A synthetic scene in the step benchmark: steps/s and bytes per particle in the CSV.
if "$BIN" bench step --scenes river-2k --threads 1 --steps 4 --repeats 2 --csv "$T/bsyn.csv" >"$T/bsyn.txt" 2>&1 &&
  head -1 "$T/bsyn.csv" | grep -q ',bytes_per_particle$' &&
  awk -F, 'NR == 2 && $1 == "river-2k" && $3 > 1900 && $NF > 50 { ok = 1 } END { exit !ok }' "$T/bsyn.csv"; then
  pass "bench step runs a synthetic river scene and reports bytes per particle"
else
  fail "bench step synthetic: $(cat "$T/bsyn.txt") $(cat "$T/bsyn.csv" 2>/dev/null)"
fi

# The neighbour benchmark: one CSV row per size, method and query (6 methods with rows,
# 5 with pairs), a PNG plot per query, the ratios.
if "$BIN" bench neighbors --sizes 500,1000 --layouts river --repeats 2 --csv "$T/nb.csv" --plot "$T/nb.png" \
  --pairs-plot "$T/nbp.png" >"$T/nb.txt" 2>&1 && [ "$(wc -l <"$T/nb.csv")" -eq 23 ] &&
  [ "$(grep -c ',pairs$' "$T/nb.csv")" -eq 10 ] && [ -s "$T/nb.png" ] && head -c 8 "$T/nb.png" | grep -q PNG &&
  head -c 8 "$T/nbp.png" | grep -q PNG && grep -q 'octree / staggered' "$T/nb.txt" &&
  grep -q 'octree-full / staggered' "$T/nb.txt" && grep -q 'pairs: octree / staggered' "$T/nb.txt" &&
  grep -q 'pairs: octree-leaves / staggered' "$T/nb.txt"; then
  pass "bench neighbors writes its table, CSV and plots"
else
  fail "bench neighbors: $(cat "$T/nb.txt") $(cat "$T/nb.csv" 2>/dev/null)"
fi

# --points: four points (0,0,0) (1,0,0) (0,1,0) (5,5,5) as float32; at radius 1.5 the first
# three are mutual neighbours: 6 list entries (3 pairs), 1.5 per point, for every exact
# method and query (sorted, octree, octree-full, hashgrid, brute with rows; octree,
# octree-full, octree-leaves, brute with pairs).
printf '\0\0\0\0\0\0\0\0\0\0\0\0''\0\0\200\077\0\0\0\0\0\0\0\0''\0\0\0\0\0\0\200\077\0\0\0\0''\0\0\240\100\0\0\240\100\0\0\240\100' >"$T/pts.f32"
if "$BIN" bench neighbors --points "$T/pts.f32" --radius 1.5 --repeats 1 --csv "$T/pts.csv" >"$T/pts.txt" 2>&1 &&
  [ "$(awk -F, '$3 != "staggered" && NR > 1 && $8 == 1.5' "$T/pts.csv" | wc -l)" -eq 9 ]; then
  pass "bench neighbors --points reads float32 triples"
else
  fail "bench neighbors --points: $(cat "$T/pts.txt") $(cat "$T/pts.csv" 2>/dev/null)"
fi

# expect_bench_error NAME PATTERN -- ARGS: exit 2, the message, no CSV left behind.
expect_bench_error() {
  local name=$1 pattern=$2
  shift 3
  "$BIN" bench "$@" --csv "$T/$name.csv" >"$T/$name.stdout" 2>"$T/$name.stderr"
  local rc=$?
  if [ $rc -eq 2 ] && grep -Eq -- "$pattern" "$T/$name.stderr" && [ ! -e "$T/$name.csv" ]; then
    pass "$name: exit 2: $(cat "$T/$name.stderr")"
  else
    fail "$name: exit $rc: $(cat "$T/$name.stderr")"
  fi
}
printf '0123456789' >"$T/short.f32"
printf '\0\0\300\177\0\0\0\0\0\0\0\0' >"$T/nan.f32"
expect_bench_error points_size 'short\.f32.*multiple of 12' -- neighbors --points "$T/short.f32" --radius 1
expect_bench_error points_nan 'nan\.f32.*point 0.*non-finite' -- neighbors --points "$T/nan.f32" --radius 1
expect_bench_error points_missing 'nope\.f32.*cannot open' -- neighbors --points "$T/nope.f32" --radius 1
expect_bench_error points_radius 'radius' -- neighbors --points "$T/pts.f32"
expect_bench_error bad_method 'kdtree.*expected' -- neighbors --methods kdtree --sizes 100
expect_bench_error bad_query 'queries.*cells.*expected rows, pairs' -- neighbors --queries cells --sizes 100
expect_bench_error pairs_plot_without_pairs 'pairs-plot.*--queries' -- neighbors --queries rows --pairs-plot "$T/x.png" --sizes 100
expect_bench_error no_job 'methods.*none of them has the queries' -- neighbors --methods octree-leaves --queries rows --sizes 100
expect_bench_error pairs_plot_no_method 'pairs-plot.*none of --methods' -- neighbors --methods sorted,hashgrid --pairs-plot "$T/x.png" --sizes 100
expect_bench_error bad_bench 'unknown benchmark' -- sideways
expect_bench_error bad_synthetic 'river-0' -- step --scenes river-0

# The carpet: meshes per frame under DIR/carpet/ and a "carpet" entry in summary.json.
"$BIN" run "$T/good.toml" --out "$T/carpet" --steps 40 -q --set output.carpet=ply,vtp --set output.interval=0.05 \
  >/dev/null 2>"$T/carpet.err"
if [ "$(ls "$T/carpet/carpet/"*.ply 2>/dev/null | wc -l)" -ge 2 ] &&
  [ "$(ls "$T/carpet/carpet/"*.ply | wc -l)" -eq "$(ls "$T/carpet/carpet/"*.vtp | wc -l)" ] &&
  head -c 3 "$(ls "$T/carpet/carpet/"*.ply | head -1)" | grep -q ply &&
  grep -q '"carpet": {' "$T/carpet/summary.json" && grep -q '"quads_last_frame"' "$T/carpet/summary.json"; then
  pass "output.carpet writes PLY and VTP meshes per frame and reports the carpet"
else
  fail "output.carpet: $(cat "$T/carpet.err") $(ls "$T/carpet" "$T/carpet/carpet" 2>&1 | head -5)"
fi
expect_error carpet_format 2 'output\.carpet.*"ply", "obj", "vtp", "glb".*stl' -- run "$T/good.toml" --set output.carpet=ply,stl

# The carpet benchmark: a CSV row per scene with the carpet's rate and the GL splat carpet's.
if "$BIN" bench carpet --scenes river-2k --steps 4 --repeats 2 --csv "$T/bc.csv" >"$T/bc.txt" 2>&1 &&
  [ "$(wc -l <"$T/bc.csv")" -eq 2 ] && head -1 "$T/bc.csv" | grep -q '^scene,particles,spacing_m' &&
  awk -F, 'NR == 2 && $7 > 0 && $15 > 0 { ok = 1 } END { exit !ok }' "$T/bc.csv"; then
  pass "bench carpet measures the quadtree carpet and the GL splat carpet"
else
  fail "bench carpet: $(cat "$T/bc.txt") $(cat "$T/bc.csv" 2>/dev/null)"
fi

# Rendering: numbered PNG frames, a poster and an MP4 whose frame count and size match;
# --no-render writes none of it.
"$BIN" run "$T/good.toml" --out "$T/render" --steps 40 -q --set output.width=320 --set output.height=180 \
  >/dev/null 2>"$T/render.err"
nframes=$(ls "$T/render/frames/"*.png 2>/dev/null | wc -l)
probe=$(ffprobe -v error -count_frames -show_entries stream=width,height,nb_read_frames -of csv=p=0 "$T/render/t.mp4" 2>&1)
# Duration: the frames at 25 frames/s, to within one frame.
dur=$(ffprobe -v error -show_entries format=duration -of csv=p=0 "$T/render/t.mp4" 2>/dev/null)
dur_ok=$(awk -v d="$dur" -v n="$nframes" 'BEGIN { print (d != "" && d - n / 25 < 0.041 && n / 25 - d < 0.041) ? 1 : 0 }')
if [ "$nframes" -ge 2 ] && [ -s "$T/render/t.png" ] && [ "$probe" = "320,180,$nframes" ] && [ "$dur_ok" -eq 1 ] &&
  grep -q '"render": {' "$T/render/summary.json"; then
  pass "run renders $nframes frames, a poster and a video ($probe, $dur s)"
else
  fail "render: frames $nframes, probe '$probe', duration '$dur', $(cat "$T/render.err")"
fi
"$BIN" run "$T/good.toml" --out "$T/norender" --steps 10 -q --no-render >/dev/null 2>&1
if [ ! -e "$T/norender/frames" ] && [ ! -e "$T/norender/t.mp4" ] && [ ! -e "$T/norender/t.png" ] &&
  [ -s "$T/norender/summary.json" ] && ! grep -q '"render"' "$T/norender/summary.json"; then
  pass "--no-render: no frames, poster or video"
else
  fail "--no-render wrote images: $(ls "$T/norender")"
fi

# No shell: a scene name and an output directory full of quotes, '%' and shell
# syntax render and encode, and nothing in them runs.
mkdir -p "$T/q'uote %d \$(touch PWNED2)"
sed "s|^name = \"t\"|name = \"x'; touch PWNED; echo '\"|" "$T/good.toml" >"$T/q'uote %d \$(touch PWNED2)/odd.toml"
abs_bin=$(realpath "$BIN")
(cd "$T/q'uote %d \$(touch PWNED2)" && "$abs_bin" run odd.toml --out "o'%06d; touch PWNED3" --steps 40 -q \
  --set output.width=160 --set output.height=96 >/dev/null 2>"$T/odd.err")
rc=$?
odd="$T/q'uote %d \$(touch PWNED2)/o'%06d; touch PWNED3"
oddframes=$(ffprobe -v error -count_frames -show_entries stream=nb_read_frames -of csv=p=0 \
  "$odd/x'; touch PWNED; echo '.mp4" 2>&1)
if [ $rc -eq 0 ] && [ -z "$(find "$T" -name 'PWNED*')" ] && [ "$oddframes" = "$(ls "$odd/frames" | wc -l)" ] &&
  grep -q '"status": "ok"' "$odd/summary.json"; then
  pass "a scene name and --out with quotes and shell syntax: video of $oddframes frames, nothing run"
else
  fail "odd names: exit $rc, frames '$oddframes', $(find "$T" -name 'PWNED*') $(cat "$T/odd.err")"
fi

# ffmpeg is looked for before the run: without it a rendering run stops at once
# (exit 2, nothing written); --no-render needs none.
PATH=/nonexistent "$BIN" run "$T/good.toml" --out "$T/noff" --steps 5 -q >/dev/null 2>"$T/noff.err"
rc=$?
if [ $rc -eq 2 ] && grep -q 'rivulet: error: render: the video needs ffmpeg.*apt-get install ffmpeg.*--no-render' "$T/noff.err" &&
  [ ! -e "$T/noff" ]; then
  pass "no ffmpeg: exit 2 before the run, nothing written"
else
  fail "no ffmpeg: exit $rc: $(cat "$T/noff.err")"
fi

# An ffmpeg that fails costs neither summary.json nor the particle files: they are
# written, the summary says why the run failed, ffmpeg's messages are kept.
mkdir -p "$T/badff"
printf '#!/bin/sh\necho "this ffmpeg always fails" >&2\nexit 1\n' >"$T/badff/ffmpeg"
chmod +x "$T/badff/ffmpeg"
PATH="$T/badff:$PATH" "$BIN" run "$T/good.toml" --out "$T/ffail" --steps 40 -q --set output.width=160 \
  --set output.height=96 >/dev/null 2>"$T/ffail.err"
rc=$?
if [ $rc -eq 1 ] && grep -q '^rivulet: error: .*ffmpeg exited with status 1.*ffmpeg\.log' "$T/ffail.err" &&
  ! grep -q 'internal error' "$T/ffail.err" &&
  grep -q '"status": "failed"' "$T/ffail/summary.json" && grep -q '"reason": ".*ffmpeg exited' "$T/ffail/summary.json" &&
  grep -q '"video": null' "$T/ffail/summary.json" && [ -s "$T/ffail/particles/000040.vtp" ] &&
  grep -q 'this ffmpeg always fails' "$T/ffail/ffmpeg.log" && [ -z "$(find "$T/ffail" -name '*.tmp*')" ]; then
  pass "failed encode: exit 1, summary.json (status failed) and particles written, ffmpeg.log kept"
else
  fail "failed encode: exit $rc: $(cat "$T/ffail.err") $(ls "$T/ffail" 2>&1)"
fi

# Without EGL (no vendor library found) a rendering run says why and what to install,
# exits 2 and writes nothing; --no-render still runs.
__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent.json "$BIN" run "$T/good.toml" --out "$T/noegl" --steps 5 -q \
  >/dev/null 2>"$T/noegl.err"
rc=$?
if [ $rc -eq 2 ] && grep -q 'rivulet: error: render: .*install.*--no-render' "$T/noegl.err" && [ ! -e "$T/noegl" ]; then
  pass "no EGL: exit 2 with what to install, nothing written"
else
  fail "no EGL: exit $rc: $(cat "$T/noegl.err")"
fi
if __EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent.json "$BIN" run "$T/good.toml" --out "$T/noegl2" --steps 5 -q \
  --no-render >/dev/null 2>&1 && [ -s "$T/noegl2/summary.json" ]; then
  pass "no EGL: --no-render still runs"
else
  fail "no EGL: --no-render failed"
fi

# The viewer under Xvfb, driven by a script: step, place a spring by clicking the
# terrain, toggle streaks, take a screenshot; the screenshot is checked for size and
# water, and the spring was placed.
if command -v xvfb-run >/dev/null 2>&1; then
  # The placed spring (the scene's first spring's water, emitted downhill) has run
  # 100 steps, 1 s, when the screenshot is taken.
  xvfb-run -a -s "-screen 0 1280x720x24" "$BIN" view cascade \
    --script "step 200; run 10; spring 640 400; run 50; toggle streaks; run 3; screenshot $T/view.png; save $T/placed.toml; resize 800 500; run 3; screenshot $T/view_small.png; quit" \
    >"$T/view.txt" 2>&1
  rc=$?
  # Water (blue well over red) around the clicked pixel, terrain far from it.
  water=0
  for dx in -6 -3 0 3 6; do
    for dy in -6 -3 0 3 6; do
      v=$(gdallocationinfo -valonly "$T/view.png" $((640 + dx)) $((400 + dy)) 2>/dev/null | tr '\n' ' ')
      set -- $v
      [ $# -eq 3 ] && [ "$3" -gt $(($1 + 30)) ] && water=$((water + 1))
    done
  done
  far=$(gdallocationinfo -valonly "$T/view.png" 900 600 2>/dev/null | tr '\n' ' ')
  set -- $far
  far_water=$([ $# -eq 3 ] && [ "$3" -gt $(($1 + 30)) ] && echo 1 || echo 0)
  if [ $rc -eq 0 ] && grep -q '1 springs placed' "$T/view.txt" && [ -s "$T/view.png" ] &&
    "$BIN" info "$T/view.png" 2>/dev/null | grep -q '1280 x 720 samples, 3 band' &&
    [ "$water" -ge 13 ] && [ "$far_water" -eq 0 ]; then
    pass "view: scripted session, spring placed, water at the click in the screenshot ($water/25)"
  else
    fail "view: exit $rc, water $water/25 at the click, $far_water far: $(cat "$T/view.txt")"
  fi
  # The window resized by the script: the next screenshot has its size. The scene saved
  # with the placed spring runs, and that spring points downhill (a nonzero velocity).
  if "$BIN" info "$T/view_small.png" 2>/dev/null | grep -q '800 x 500 samples, 3 band'; then
    pass "view: the image follows the resized window (800 x 500)"
  else
    fail "view: after resize 800 500 the screenshot is $("$BIN" info "$T/view_small.png" 2>&1 | grep size)"
  fi
  if grep -q 'placed in the viewer' "$T/placed.toml" &&
     ! grep -A8 'placed in the viewer' "$T/placed.toml" | grep -q '^velocity = \[0, 0, 0\]' &&
     "$BIN" run "$T/placed.toml" --steps 20 --no-render --out "$T/placed_run" -q >/dev/null 2>&1 &&
     [ "$(grep -c '^\[\[springs\]\]' "$T/placed.toml")" -ge 2 ]; then
    pass "view: the scene saved with its placed spring (moving downhill) runs"
  else
    fail "view: saved scene: $(tail -12 "$T/placed.toml" 2>&1)"
  fi
  xvfb-run -a "$BIN" view cascade --script "fly away" >"$T/view_bad.txt" 2>&1
  if [ $? -eq 2 ] && grep -q "unknown command 'fly'" "$T/view_bad.txt"; then
    pass "view: a bad script command is an error"
  else
    fail "view: bad script: $(cat "$T/view_bad.txt")"
  fi
else
  fail "view: xvfb-run is missing (the set-up installs xvfb)"
fi

# A step that breaks the CFL condition is reported.
"$BIN" run "$T/good.toml" --out "$T/cfl" --steps 10 -q --set sim.dt=0.05 >/dev/null 2>"$T/cfl.err"
if grep -q 'warning: .* broke the CFL condition' "$T/cfl.err" && grep -q '"cfl_warning_steps": [1-9]' "$T/cfl/summary.json"; then
  pass "CFL warning printed and counted"
else
  fail "CFL warning: $(cat "$T/cfl.err")"
fi

# Progress without a terminal: a line every 10 s or 5 % on stderr (here stderr is a
# file); -q silences it.
scene "$T/prog.toml" '[[springs]]' 'position = [5.0, 5.0, 3.0]' 'rate = 200' 'radius = [0.1, 0.1]' \
  '[sph]' 'h = 0.5' '[output]' 'render = false'
"$BIN" run "$T/prog.toml" --duration 1 --out "$T/prog" >/dev/null 2>"$T/prog.err"
"$BIN" run "$T/prog.toml" --duration 1 --out "$T/progq" -q >/dev/null 2>"$T/progq.err"
lines=$(grep -c '^rivulet: *[0-9]*%  t=' "$T/prog.err")
if [ "$lines" -ge 10 ] && ! grep -q '%  t=' "$T/progq.err"; then
  pass "progress without a terminal: $lines lines, none with -q"
else
  fail "progress without a terminal: $lines lines ($(head -c 200 "$T/prog.err")); with -q: $(head -c 200 "$T/progq.err")"
fi

# -v: the stage timings at the end.
"$BIN" run "$T/prog.toml" --steps 20 --out "$T/verbose" -q -v >/dev/null 2>"$T/verbose.err"
if grep -q 'stage timings' "$T/verbose.err" && grep -Eq '^  forces +[0-9.]+ ms' "$T/verbose.err"; then
  pass "-v prints the stage timings"
else
  fail "-v: $(head -c 300 "$T/verbose.err")"
fi

# peak_rss_mb is the process's own: started by a parent holding 400 MiB, a small run
# reports far less (getrusage's peak is kept across exec).
python3 -c '
import os, sys
hold = bytearray(400 << 20)
for i in range(0, len(hold), 4096): hold[i] = 1
os.execv(sys.argv[1], sys.argv[1:])' "$BIN" run "$T/prog.toml" --steps 5 --out "$T/rss" -q >/dev/null 2>&1
rss=$(sed -n 's/.*"peak_rss_mb": \([0-9.]*\).*/\1/p' "$T/rss/summary.json")
if [ -n "$rss" ] && awk -v r="$rss" 'BEGIN { exit !(r > 1 && r < 300) }'; then
  pass "peak_rss_mb is the process's own ($rss MiB under a 400 MiB parent)"
else
  fail "peak_rss_mb: '$rss' MiB under a 400 MiB parent"
fi

# A run directory the run owns: a second run into it is refused; --overwrite removes
# the first run's files (and only those) first; a killed run's are removed too.
mkdir -p "$T/own" && echo "mine" >"$T/own/notes.txt"
"$BIN" run "$T/prog.toml" --duration 2 --set output.interval=0.1 --out "$T/own" -q >/dev/null 2>&1
first=$(find "$T/own/particles" -name '*.vtp' | wc -l)
"$BIN" run "$T/prog.toml" --duration 0.5 --set output.interval=0.1 --out "$T/own" -q >/dev/null 2>"$T/own2.err"
rc=$?
if [ "$rc" -eq 2 ] && grep -q 'holds the files of an earlier run' "$T/own2.err" &&
   [ "$(find "$T/own/particles" -name '*.vtp' | wc -l)" -eq "$first" ]; then
  pass "a second run into a run's directory is refused (exit 2), the first's files intact"
else
  fail "second run into a run's directory: exit $rc: $(cat "$T/own2.err")"
fi
"$BIN" run "$T/prog.toml" --duration 0.5 --set output.interval=0.1 --out "$T/own" --overwrite -q >/dev/null 2>&1
vtp=$(find "$T/own/particles" -name '*.vtp' | wc -l)
pvd=$(grep -c '<DataSet' "$T/own/particles.pvd")
if [ "$first" -gt "$vtp" ] && [ "$vtp" -eq "$pvd" ] && [ "$(cat "$T/own/notes.txt")" = "mine" ] &&
   grep -q '^status done' "$T/own/manifest.txt" && grep -q '^keep notes.txt' "$T/own/manifest.txt"; then
  pass "--overwrite: $vtp particle files for $pvd in the index (the first run wrote $first), notes.txt kept"
else
  fail "--overwrite: $vtp particle files, $pvd in the index, first run $first; notes: $(cat "$T/own/notes.txt")"
fi
"$BIN" run "$T/prog.toml" --duration 1000 --set output.interval=0.1 --out "$T/killed" -q >/dev/null 2>&1 &
kpid=$!
for _ in $(seq 50); do [ -n "$(find "$T/killed/particles" -name '*.vtp' 2>/dev/null | head -1)" ] && break; sleep 0.1; done
sleep 0.5
kill -KILL "$kpid" 2>/dev/null
wait "$kpid" 2>/dev/null
kvtp=$(find "$T/killed/particles" -name '*.vtp' | wc -l)
kpvd=$(grep -c '<DataSet' "$T/killed/particles.pvd" 2>/dev/null || echo 0)
if [ "$kpvd" -gt 0 ] && [ "$kpvd" -le "$kvtp" ] && [ "$kpvd" -ge $((kvtp - 1)) ]; then
  pass "a run killed with SIGKILL leaves a .pvd listing $kpvd of its $kvtp particle files"
else
  fail "after SIGKILL: $kvtp particle files, $kpvd in the .pvd"
fi
"$BIN" run "$T/prog.toml" --duration 0.3 --set output.interval=0.1 --out "$T/killed" --overwrite -q >/dev/null 2>&1
vtp=$(find "$T/killed/particles" -name '*.vtp' | wc -l)
pvd=$(grep -c '<DataSet' "$T/killed/particles.pvd")
if [ "$vtp" -eq "$pvd" ] && [ -z "$(find "$T/killed" -name '*.tmp*')" ]; then
  pass "--overwrite after a SIGKILL: $vtp particle files, $pvd in the index, no temporary files"
else
  fail "--overwrite after a SIGKILL: $vtp particle files, $pvd in the index: $(find "$T/killed" -type f | head -5 | tr '\n' ' ')"
fi

# A flood run writes its answers: five GeoTIFFs, gauges, a map, the report in
# summary.json and on stdout.
scene "$T/flood.toml" '[sph]' 'h = 0.8' \
  '[[hydrographs]]' 'point = [5.0, 8.0]' 'radius = 0.3' 'spread = 1.0' 'table = [[0.0, 2.0], [0.2, 2.0]]' \
  '[[places]]' 'name = "gauge"' 'point = [5.0, 4.0]' \
  '[[places]]' 'name = "peak"' 'point = [9.5, 9.5]' '[output]' 'render = false'
if "$BIN" run "$T/flood.toml" --out "$T/fl" -q >"$T/flood.txt" 2>&1; then
  missing=""
  for f in max_depth.tif arrival_time.tif max_depth_time.tif wet_duration.tif max_speed.tif gauges.csv gauges.png map.png max_depth.png arrival_time.png max_speed.png flood.gpkg; do
    [ -s "$T/fl/flood/$f" ] || missing="$missing $f"
  done
  if [ -n "$missing" ]; then
    fail "flood run: missing$missing"
  elif ! grep -q '"flood"' "$T/fl/summary.json" || ! grep -q '"reached"' "$T/fl/summary.json"; then
    fail "flood run: summary.json lacks the flood report"
  elif ! grep -Eq '^  gauge +point' "$T/flood.txt"; then
    fail "flood run: no report on stdout: $(head -c 300 "$T/flood.txt")"
  elif ! gdalinfo "$T/fl/flood/max_depth.tif" >/dev/null 2>&1; then
    fail "flood run: gdalinfo cannot read max_depth.tif"
  elif [ "$(head -1 "$T/fl/flood/gauges.csv")" != "time_s,gauge_depth_m,gauge_level_m,gauge_speed_m_s,peak_depth_m,peak_level_m,peak_speed_m_s" ]; then
    fail "flood run: gauges.csv header: $(head -1 "$T/fl/flood/gauges.csv")"
  else
    pass "flood run: rasters, gauges, map and report written"
  fi
else
  fail "flood run failed: $(tail -3 "$T/flood.txt")"
fi

# SIGINT ends a run cleanly: summary.json is written and marked interrupted.
"$BIN" run "$T/good.toml" --out "$T/intr" --duration 1000 -q >/dev/null 2>&1 &
pid=$!
for _ in $(seq 50); do [ -d "$T/intr/particles" ] && break; sleep 0.1; done
sleep 0.5
kill -INT $pid
wait $pid
rc=$?
if [ $rc -eq 130 ] && grep -q '"interrupted": true' "$T/intr/summary.json" &&
  grep -q '"status": "interrupted"' "$T/intr/summary.json" && grep -q '"reason": "interrupted by SIGINT"' "$T/intr/summary.json"; then
  pass "SIGINT: exit 130, summary.json written and marked interrupted"
else
  fail "SIGINT: exit $rc, summary: $(head -c 200 "$T/intr/summary.json" 2>/dev/null)"
fi

# SIGTERM, as a scheduler or `timeout` sends it, stops a rendering run within a
# second or two: exit 130, summary.json marked interrupted, the frames kept, no video.
"$BIN" run "$T/good.toml" --out "$T/term" --duration 1000 -q --set output.width=160 --set output.height=96 \
  >/dev/null 2>"$T/term.err" &
pid=$!
for _ in $(seq 50); do [ -d "$T/term/frames" ] && break; sleep 0.1; done
sleep 1
start=$(date +%s%N)
kill -TERM $pid
wait $pid
rc=$?
ms=$((($(date +%s%N) - start) / 1000000))
if [ $rc -eq 130 ] && [ $ms -lt 2500 ] && grep -q '"status": "interrupted"' "$T/term/summary.json" &&
  grep -q '"reason": "interrupted by SIGTERM"' "$T/term/summary.json" && [ -s "$T/term/frames/000000.png" ] &&
  [ ! -e "$T/term/t.mp4" ]; then
  pass "SIGTERM: exit 130 in $ms ms, summary.json marked interrupted"
else
  fail "SIGTERM: exit $rc after $ms ms: $(cat "$T/term.err") $(head -c 300 "$T/term/summary.json" 2>/dev/null)"
fi

# A particle going non-finite stops the run at that step (exit 3), said on stderr
# and in summary.json; sim.on_instability = "remove" drops them and goes on.
"$BIN" run "$T/good.toml" --out "$T/unst" -q --no-render --set sph.h=3e9 >/dev/null 2>"$T/unst.err"
rc=$?
if [ $rc -eq 3 ] && grep -Eq 'rivulet: error: step [0-9]+ \(t = .* s\): [0-9]+ particle\(s\) became non-finite \(first id [0-9]+\)' "$T/unst.err" &&
  grep -q '"status": "failed"' "$T/unst/summary.json" && grep -q '"reason": "step ' "$T/unst/summary.json"; then
  pass "non-finite particles: exit 3 at the step, summary.json status failed"
else
  fail "non-finite particles: exit $rc: $(cat "$T/unst.err")"
fi
"$BIN" run "$T/good.toml" --out "$T/unsr" -q --no-render --set sph.h=3e9 --set 'sim.on_instability="remove"' \
  >/dev/null 2>"$T/unsr.err"
rc=$?
if [ $rc -eq 0 ] && grep -q 'warning: step .* became non-finite .*removed' "$T/unsr.err" &&
  grep -q '"status": "ok"' "$T/unsr/summary.json" && grep -Eq '"nan_particles": [1-9]' "$T/unsr/summary.json" &&
  grep -q '"steps": 40' "$T/unsr/summary.json"; then
  pass "sim.on_instability = remove: the run goes on, the removed particles counted"
else
  fail "on_instability remove: exit $rc: $(cat "$T/unsr.err")"
fi

# The fluid models and the validation suite.
expect_error bad_model 2 'sph\.model.*wcsph' -- run cascade --set 'sph.model="nope"'
expect_error validate_unknown 2 "no_such.*hydrostatic_tank" -- validate no_such
expect_error validate_resolution 2 "--resolution.*coarse" -- validate energy --resolution huge
"$BIN" validate energy column_collapse --out "$T/val" -q >"$T/val.stdout" 2>&1
rc=$?
if [ $rc -eq 0 ] && [ -s "$T/val/energy.csv" ] && [ -s "$T/val/energy.png" ] && [ -s "$T/val/column_collapse.png" ] &&
  grep -q '"pass": true' "$T/val/validation.json" && grep -q '| energy | wcsph | coarse' "$T/val/validation.md"; then
  pass "validate: exit 0, CSV, PNG, validation.json and validation.md written"
else
  fail "validate: exit $rc: $(head -c 300 "$T/val.stdout")"
fi

# Checkpoint and resume: a flood killed with SIGKILL after a checkpoint, or stopped
# with SIGTERM, and resumed (at another thread count) ends with the same files and
# counts as a run never stopped.
same_run() {  # same_run DIR_A DIR_B: the same files (but summary and manifest) and counts
  local a=$1 b=$2 k
  (cd "$a" && find . -type f ! -name summary.json ! -name manifest.txt | sort | xargs md5sum) >"$T/same_a.md5"
  (cd "$b" && find . -type f ! -name summary.json ! -name manifest.txt | sort | xargs md5sum) >"$T/same_b.md5"
  diff -q "$T/same_a.md5" "$T/same_b.md5" >/dev/null || return 1
  for k in steps emitted alive run kinetic_energy_j neighbor_list_rebuilds dam_contacts samples; do
    [ "$(grep -o "\"$k\": [-0-9.e+]*" "$a/summary.json")" = "$(grep -o "\"$k\": [-0-9.e+]*" "$b/summary.json")" ] || return 1
  done
}
"$BIN" run flood --duration 4 --no-render --threads 2 --out "$T/ck_ref" -q >/dev/null 2>&1
"$BIN" run flood --duration 4 --no-render --threads 2 --checkpoint-interval 0.5 --out "$T/ck_kill" -q >/dev/null 2>&1 &
kpid=$!
for _ in $(seq 600); do [ -e "$T/ck_kill/checkpoint.bin" ] && break; sleep 0.02; done
sleep 0.1
{ kill -KILL "$kpid"; wait "$kpid"; } 2>/dev/null
written=$(grep -c '^file' "$T/ck_kill/manifest.txt")  # 0: the manifest of a run under way lists none
"$BIN" resume "$T/ck_kill" --threads 1 >"$T/ck_resume.out" 2>&1
rc=$?
if [ $rc -eq 0 ] && [ "$written" -eq 0 ] && grep -q 'resumed at step' "$T/ck_resume.out" && same_run "$T/ck_ref" "$T/ck_kill" &&
   [ ! -e "$T/ck_kill/checkpoint.bin" ] && grep -q '"resumed_at_step": [0-9]' "$T/ck_kill/summary.json"; then
  pass "SIGKILL after a checkpoint, resume at 1 thread: files and counts identical to the uninterrupted run ($(grep -o 'resumed at step [0-9]*' "$T/ck_resume.out"))"
else
  fail "resume after SIGKILL: exit $rc: $(tail -c 300 "$T/ck_resume.out"); $(diff "$T/same_a.md5" "$T/same_b.md5" | head -4 | tr '\n' ' ')"
fi
"$BIN" run flood --duration 4 --no-render --threads 2 --checkpoint-interval 100 --out "$T/ck_term" -q >/dev/null 2>&1 &
kpid=$!
for _ in $(seq 600); do [ -d "$T/ck_term/particles" ] && break; sleep 0.02; done
kill -TERM "$kpid" 2>/dev/null
wait "$kpid"
rc=$?
ckpt=$([ -e "$T/ck_term/checkpoint.bin" ] && echo yes || echo no)
"$BIN" resume "$T/ck_term" -q >/dev/null 2>"$T/ck_term.err"
rc2=$?
if [ $rc -eq 130 ] && [ "$ckpt" = yes ] && [ $rc2 -eq 0 ] && same_run "$T/ck_ref" "$T/ck_term"; then
  pass "SIGTERM takes a checkpoint (exit 130), resume finishes it identically"
else
  fail "SIGTERM then resume: exit $rc, checkpoint $ckpt, resume exit $rc2: $(cat "$T/ck_term.err")"
fi
resume_refused() {  # resume_refused WHAT DIR PATTERN: exit 2 with a message matching PATTERN
  "$BIN" resume "$2" -q >/dev/null 2>"$T/refused.err"
  local rc=$?
  if [ $rc -eq 2 ] && grep -q "$3" "$T/refused.err"; then
    pass "resume $1: exit 2: $(cat "$T/refused.err")"
  else
    fail "resume $1: exit $rc: $(cat "$T/refused.err")"
  fi
}
resume_refused "of a finished run" "$T/ck_term" 'nothing to resume'
resume_refused "without a checkpoint" "$T/nowhere" 'no checkpoint here'
expect_error checkpoint_interval 2 '--checkpoint-interval.*>= 1e-6' -- run rock --checkpoint-interval -1
expect_error checkpoint_interval_nan 2 '--checkpoint-interval.*>= 1e-6' -- run rock --checkpoint-interval nan

# A busy machine: a run that chooses its own thread count leaves the other runnable
# processes their cores (at least one thread); a count given is kept.
yes >/dev/null &
ypid=$!
sleep 0.3
"$BIN" run rock --steps 5 --no-render --out "$T/busy" >/dev/null 2>"$T/busy.err"
"$BIN" run rock --steps 5 --no-render --threads 2 --out "$T/busy2" >/dev/null 2>"$T/busy2.err"
kill "$ypid" 2>/dev/null
wait "$ypid" 2>/dev/null
busy=$(grep -o '[0-9]* thread(s)' "$T/busy.err" | head -1 | grep -o '^[0-9]*')
cap=$(( $(nproc) > 1 ? $(nproc) - 1 : 1 ))
if [ -n "$busy" ] && [ "$busy" -le "$cap" ] && grep -q ' 2 thread(s)' "$T/busy2.err"; then
  pass "beside a busy process: $busy thread(s) of $(nproc) cores by default, --threads 2 kept"
else
  fail "busy machine: $(cat "$T/busy.err" | head -2) / $(head -1 "$T/busy2.err")"
fi

# --max-memory: what a run may plan for.
expect_error max_memory_bad 2 "--max-memory.*512M.*12X" -- run rock --max-memory 12X
expect_error max_memory_reservoir 2 'dams\[0\]\.max_particles.*--max-memory 1\.0 MB' -- run flood --max-memory 1M --no-render
"$BIN" run rock --max-memory 200K --no-render --out "$T/mm" -q >/dev/null 2>"$T/mm.err"
rc=$?
if [ $rc -eq 3 ] && grep -q 'more than the 205 kB allowed (--max-memory 205 kB)' "$T/mm.err" &&
   grep -q '"status": "failed"' "$T/mm/summary.json"; then
  pass "a run outgrowing --max-memory stops as failed (exit 3): $(cat "$T/mm.err")"
else
  fail "a run outgrowing --max-memory: exit $rc: $(cat "$T/mm.err")"
fi

# A run's directory reproduces it: scene.resolved.toml (every --set, --seed and --steps
# applied, the relative places file made absolute) run again from elsewhere writes the
# same particle files and flood rasters, byte for byte.
mkdir -p "$T/repro/scenes"
printf '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "g"}, "geometry": {"type": "Point", "coordinates": [5.0, 3.0]}}]}\n' >"$T/repro/scenes/places.geojson"
scene "$T/repro/scenes/s.toml" '[sph]' 'h = 0.8' \
  '[[hydrographs]]' 'point = [5.0, 8.0]' 'radius = 0.3' 'spread = 1.0' 'table = [[0.0, 2.0], [0.2, 2.0]]' \
  '[flood]' 'places_file = "places.geojson"' 'places_coords = "world"' '[output]' 'render = false' 'interval = 0.05'
(cd "$T/repro" && "$BIN" run scenes/s.toml --steps 30 --seed 7 --set sph.viscosity=0.3 --out first -q >/dev/null 2>"$T/repro1.err")
rc1=$?
(cd / && "$BIN" run "$T/repro/first/scene.resolved.toml" --out "$T/repro/again" -q >/dev/null 2>"$T/repro2.err")
rc2=$?
if [ $rc1 -ne 0 ] || [ $rc2 -ne 0 ]; then
  fail "reproduce a run: exit $rc1 / $rc2: $(head -2 "$T/repro1.err") $(head -2 "$T/repro2.err")"
else
  differ=""
  n=0
  for f in $(cd "$T/repro/first" && find particles flood -type f \( -name '*.vtp' -o -name '*.tif' -o -name '*.csv' \) | sort); do
    n=$((n + 1))
    cmp -s "$T/repro/first/$f" "$T/repro/again/$f" || differ="$differ $f"
  done
  steps=$(grep -o '"steps": [0-9]*' "$T/repro/again/summary.json" | head -1)
  if [ -n "$differ" ]; then
    fail "reproduce a run: files differ:$differ"
  elif [ "$n" -lt 5 ]; then
    fail "reproduce a run: only $n files compared"
  elif [ "$steps" != '"steps": 30' ]; then
    fail "reproduce a run: the repeat ran $steps, expected 30 steps"
  elif ! grep -q '"command_line": ".*--seed 7 --set sph.viscosity=0.3' "$T/repro/first/summary.json" ||
       ! grep -q '"started_utc": "20' "$T/repro/first/summary.json"; then
    fail "reproduce a run: summary.json lacks the command line or the date"
  elif ! grep -q "^places_file = '$T/repro/scenes/places.geojson'" "$T/repro/first/scene.resolved.toml"; then
    fail "reproduce a run: the places file is not absolute in scene.resolved.toml"
  else
    pass "reproduce a run: $n files identical from scene.resolved.toml, 30 steps"
  fi
fi

if [ $fails -ne 0 ]; then
  echo "$fails CLI check(s) failed"
  exit 1
fi
echo "all CLI checks passed"
