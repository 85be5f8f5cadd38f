#!/usr/bin/env bash
# CPU benchmark: vdbmarch against OpenVDB's vdb_render (package libopenvdb-tools) on the same
# grid, resolution, camera, primary/shadow step sizes in voxels, light, medium and threads.
# Writes docs/results/cpu-vs-vdb_render.md. Usage: bench/cpu_vs_vdb_render.sh [build-dir]
#
# Same scene, same physics: vdb_render's absorption and scattering are per voxel (it attenuates
# by exp(-sigma rho step) with the step in voxels), ours are per world unit, so ours are its
# values divided by the voxel size; it has no phase function (ours is 1/(4 pi) for g = 0), so
# our light's intensity is 4 pi; its `-gain` (a made-up dimming of shadow attenuation with
# distance) is set to 0. Its cutoff (0.005) does two things, both biased: samples of density
# below it count as empty, and a ray stops once |T|^2 < 0.005, i.e. grey T < 0.0408. The
# "as vdb_render" rows ask vdbmarch for the same (--min-density 0.005 --cutoff 0.0408). The
# default rows are vdbmarch's defaults: no cutoffs, Russian roulette on transmittance and on
# shadow rays (unbiased); "no roulette" turns both off.
# Both write ZIP-compressed EXRs (each one's default).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
exe=$build/cli/vdbmarch
grid=$root/data/grids/cloud.vdb
res=${RES:-960x540}
threads=${THREADS:-$(nproc)}
step=${STEP:-1}
shadow=${SHADOW:-3}
repeats=${REPEATS:-5}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
command -v vdb_render >/dev/null || { echo "vdb_render not found (apt-get install libopenvdb-tools)" >&2; exit 1; }
[ -x "$exe" ] || { echo "$exe not found: build first" >&2; exit 1; }

voxel=$("$exe" info "$grid" | awk '/voxel size/ {print $3; exit}')
read -r sa ss intensity < <(python3 -c "import math; v=$voxel; print(0.1/v, 1.5/v, 4*math.pi)")
cat >"$tmp/scene.json" <<JSON
{
  "camera": {"position": [0.0, 0.3, 4.2], "lookat": [0, 0, 0], "fov": 42},
  "lights": [{"type": "directional", "direction": [0.3, 0.3, 0.0], "color": 0.7, "intensity": $intensity}],
  "medium": {"sigma_a": $sa, "sigma_s": $ss, "g": 0.0},
  "density": {"type": "grid", "file": "$grid"},
  "render": {"step_size_voxels": $step, "shadow_step_size_voxels": $shadow}
}
JSON

best() { sort -g | head -1; }
# Runs a command once, as configuration `name`: appends its wall time and render time (ours
# from --stats-json, vdb_render's from its -v report) to $tmp/name.wall and $tmp/name.render.
once() {
  local name=$1 s e; shift
  s=$(date +%s.%N)
  if [ "$1" = vdb_render ]; then
    "$@" -v >"$tmp/v.txt" 2>&1; e=$(date +%s.%N)
    awk '/ray-tracing/ {getline; print $(NF-1); exit}' "$tmp/v.txt" >>"$tmp/$name.render"
  else
    "$@" --stats-json "$tmp/$name.json" >/dev/null 2>&1; e=$(date +%s.%N)
    python3 -c "import json; print(json.load(open('$tmp/$name.json'))['seconds'])" >>"$tmp/$name.render"
  fi
  python3 -c "print($e - $s)" >>"$tmp/$name.wall"
}
stat() { python3 -c "import json; print(json.load(open('$1'))['$2'])"; }
ours() { "$exe" render "$tmp/scene.json" --res "$res" --threads "$threads" -q "$@"; }
matched=(--min-density 0.005 --cutoff 0.0408)
noroulette=(--roulette 0 --shadow-roulette 0)
peer=(vdb_render "$grid" "$tmp/peer.exr" -res "$res" -translate 0,0.3,4.2 -lookat 0,0,0 -fov 42
  -step "$step" -shadowstep "$shadow" -cpus "$threads" -absorb 0.1,0.1,0.1 -scatter 1.5,1.5,1.5
  -light 0.3,0.3,0,0.7,0.7,0.7 -gain 0 -cutoff 0.005 -compression zip)

# The configurations take turns, so a slow spell of this shared machine hits them all alike;
# each keeps its fastest run.
for _ in $(seq "$repeats"); do
  once peer "${peer[@]}"
  once default ours -o "$tmp/default.exr"
  once default_noskip ours -o "$tmp/default_noskip.exr" --no-skip
  once plain ours -o "$tmp/plain.exr" "${noroulette[@]}"
  once match ours -o "$tmp/match.exr" "${matched[@]}"
  once match_plain ours -o "$tmp/match_plain.exr" "${matched[@]}" "${noroulette[@]}"
  once start "$exe" render "$tmp/scene.json" --res 8x8 --threads "$threads" -q -o "$tmp/tiny.exr"
done
names=(default default_noskip plain match match_plain)
for name in peer "${names[@]}" start; do
  printf -v "t_$name" '%s' "$(best <"$tmp/$name.wall")"
  printf -v "r_$name" '%s' "$(best <"$tmp/$name.render")"
  [ "$name" = peer ] || printf -v "samples_$name" '%s' "$(stat "$tmp/$name.json" density_samples)"
done
# The reference: a quarter of the steps' length, double-precision attenuation, no cutoffs.
ours -o "$tmp/reference.exr" --step-voxels "$(python3 -c "print($step / 4)")" \
  --shadow-step-voxels "$(python3 -c "print($shadow / 4)")" --attenuation pow "${noroulette[@]}"
rmse() { "$exe" compare "$tmp/reference.exr" "$1" | awk '/^rmse/ {print $2}'; }
for name in peer "${names[@]}"; do
  printf -v "e_$name" '%s' "$(rmse "$tmp/$name.exr")"
done
diff_match=$("$exe" compare "$tmp/peer.exr" "$tmp/match.exr")
diff_skip=$("$exe" compare "$tmp/default_noskip.exr" "$tmp/default.exr" | head -1)

ratio() { python3 -c "print(f'{$t_peer / $1:.2f}')"; }
row() {  # settings, name
  local t r n e
  t="t_$2" r="r_$2" n="samples_$2" e="e_$2"
  printf '| vdbmarch | %s | %.3f | %.3f | %s | %s | %.4f |\n' "$1" "${!t}" "${!r}" \
    "$(python3 -c "print(f'{${!n} / 1e6:.1f} M')")" "$(ratio "${!t}")" "${!e}"
}
out=$root/docs/results/cpu-vs-vdb_render.md
mkdir -p "$(dirname "$out")"
{
  echo "# vdbmarch vs vdb_render on the CPU"
  echo
  echo "Written by \`bench/cpu_vs_vdb_render.sh\` on $(date -u +%Y-%m-%d) at commit $(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown) ($(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))."
  echo "Grid \`data/grids/cloud.vdb\` ($(du -h "$grid" | cut -f1), voxel $voxel), $res, primary step $step voxel(s), shadow step $shadow voxels,"
  echo "one directional light, absorb 0.1 / scatter 1.5 per voxel (vdb_render's defaults), $threads threads;"
  echo "wall seconds of the whole run (start-up, grid load, render, EXR write) and render seconds alone,"
  echo "each the fastest of $repeats runs taken in turns (this machine is shared: single runs vary by up to 30%)."
  echo "The scene is the same for both: see the script's header for how vdb_render's units map to ours."
  echo
  echo "RMSE: all RGBA values against a reference march of a quarter of the step lengths, pow, no cutoffs or roulettes."
  echo
  echo "| renderer | settings | wall s | render s | density samples | vdb_render / this (wall) | RMSE |"
  echo "| --- | --- | --- | --- | --- | --- | --- |"
  printf '| vdb_render (OpenVDB %s) | -cutoff 0.005 -gain 0 | %.3f | %.3f | - | 1.00 | %.4f |\n' \
    "$(vdb_render -version 2>&1 | grep -o '[0-9.]*' | head -1)" "$t_peer" "$r_peer" "$e_peer"
  row "default (unbiased): roulette $(stat "$tmp/default.json" roulette | xargs printf '%.2g'), shadow roulette $(stat "$tmp/default.json" shadow_roulette | xargs printf '%.2g')" default
  row "default, no empty-space skipping: --no-skip" default_noskip
  row "unbiased, no roulette: --roulette 0 --shadow-roulette 0" plain
  row "as vdb_render: --min-density 0.005 --cutoff 0.0408" match
  row "as vdb_render, no roulette" match_plain
  echo
  printf 'vdbmarch start-up (an 8x8 render: process start, crash-isolated VDB parse, NanoVDB conversion, majorant cells, EXR write): %.3f s.\n' "$t_start"
  echo
  echo "Image check (\`vdbmarch compare\`, all RGBA values):"
  echo
  echo '```'
  echo "vdb_render vs vdbmarch as vdb_render:"
  echo "$diff_match"
  echo "skipping on vs off, default: $diff_skip"
  echo '```'
  cat "$root/bench/cpu_vs_vdb_render.analysis.md"
} >"$out"
cat "$out"
