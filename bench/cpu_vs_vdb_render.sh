#!/usr/bin/env bash
# CPU benchmark: vdbmarch against OpenVDB's vdb_render (package libopenvdb-tools) on the same
# grid, resolution, camera, primary/shadow step sizes in voxels, light, medium and threads.
# Writes docs/results/cpu-vs-vdb_render.md. Usage: bench/cpu_vs_vdb_render.sh [build-dir]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
exe=$build/cli/vdbmarch
grid=$root/data/grids/cloud.vdb
res=${RES:-960x540}
threads=${THREADS:-$(nproc)}
step=${STEP:-1}
shadow=${SHADOW:-3}
repeats=${REPEATS:-3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
command -v vdb_render >/dev/null || { echo "vdb_render not found (apt-get install libopenvdb-tools)" >&2; exit 1; }

# vdb_render's defaults: absorb 0.1, scatter 1.5, light direction (0.3, 0.3, 0), colour 0.7.
cat >"$tmp/scene.json" <<JSON
{
  "camera": {"position": [0.0, 0.3, 4.2], "lookat": [0, 0, 0], "fov": 42},
  "lights": [{"type": "directional", "direction": [0.3, 0.3, 0.0], "color": 0.7, "intensity": 1.0}],
  "medium": {"sigma_a": 0.1, "sigma_s": 1.5, "g": 0.0},
  "density": {"type": "grid", "file": "$grid"},
  "render": {"step_size_voxels": $step, "shadow_step_size_voxels": $shadow}
}
JSON

best() { sort -g | head -1; }
timeit() {  # runs "$@" $repeats times, prints the fastest wall time in seconds
  for _ in $(seq "$repeats"); do
    local s e
    s=$(date +%s.%N); "$@" >/dev/null 2>&1; e=$(date +%s.%N)
    python3 -c "print($e - $s)"
  done | best
}

t_peer=$(timeit vdb_render "$grid" "$tmp/peer.exr" -res "$res" -translate 0,0.3,4.2 -lookat 0,0,0 -fov 42 \
  -step "$step" -shadowstep "$shadow" -cpus "$threads" -absorb 0.1,0.1,0.1 -scatter 1.5,1.5,1.5 -compression none)
t_ours=$(timeit "$exe" render "$tmp/scene.json" -o "$tmp/ours.exr" --res "$res" --threads "$threads" -q)
t_cut=$(timeit "$exe" render "$tmp/scene.json" -o "$tmp/cut.exr" --res "$res" --threads "$threads" --cutoff 0.005 -q)
t_noskip=$(timeit "$exe" render "$tmp/scene.json" -o "$tmp/noskip.exr" --res "$res" --threads "$threads" --no-skip -q)
"$exe" render "$tmp/scene.json" -o "$tmp/ours.exr" --res "$res" --threads "$threads" -q --stats-json "$tmp/stats.json"
samples=$(python3 -c "import json; print(json.load(open('$tmp/stats.json'))['density_samples'])")
"$exe" render "$tmp/scene.json" -o "$tmp/noskip.exr" --res "$res" --threads "$threads" -q --no-skip --stats-json "$tmp/stats2.json"
samples_noskip=$(python3 -c "import json; print(json.load(open('$tmp/stats2.json'))['density_samples'])")

ratio=$(python3 -c "print(f'{$t_peer / $t_ours:.2f}')")
ratio_cut=$(python3 -c "print(f'{$t_peer / $t_cut:.2f}')")
out=$root/docs/results/cpu-vs-vdb_render.md
mkdir -p "$(dirname "$out")"
{
  echo "# vdbmarch vs vdb_render on the CPU"
  echo
  echo "Written by \`bench/cpu_vs_vdb_render.sh\` on $(date -u +%Y-%m-%d) ($(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))."
  echo "Grid \`data/grids/cloud.vdb\` ($(du -h "$grid" | cut -f1)), $res, primary step $step voxel(s), shadow step $shadow voxels,"
  echo "one directional light, absorb 0.1 / scatter 1.5 (vdb_render's defaults), $threads threads; fastest of $repeats runs."
  echo
  echo "| renderer | settings | seconds | vdb_render / this |"
  echo "| --- | --- | --- | --- |"
  printf '| vdb_render (OpenVDB %s) | defaults (cutoff 0.005) | %.3f | 1.00 |\n' "$(vdb_render -version 2>&1 | grep -o '[0-9.]*' | head -1)" "$t_peer"
  printf '| vdbmarch | no cutoff (unbiased), skipping | %.3f | %s |\n' "$t_ours" "$ratio"
  printf '| vdbmarch | cutoff 0.005 (as vdb_render) | %.3f | %s |\n' "$t_cut" "$ratio_cut"
  printf '| vdbmarch | no cutoff, no empty-space skipping | %.3f | %s |\n' "$t_noskip" "$(python3 -c "print(f'{$t_peer / $t_noskip:.2f}')")"
  echo
  echo "vdbmarch took $samples density samples (primary + shadow) with skipping, $samples_noskip without."
  cat "$root/bench/cpu_vs_vdb_render.analysis.md"
} >"$out"
cat "$out"
