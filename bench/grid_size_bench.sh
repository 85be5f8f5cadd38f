#!/usr/bin/env bash
# Samples per second against grid size on one backend: a two-octave noise cloud (written to
# DIR/smooth.json; data/scenes/cloud.json's shape, with noise cheap enough to bake 10^9 voxels
# in seconds on 16 cores) baked at each voxel size (one grid that fits a GPU's L2, one of over
# 2 GB), converted to .nvdb, rendered at 1920x1080 with 100 steps, 10 shadow steps and the one
# light of a bare grid's scene. Each render runs ROUNDS times (default 3); the table gives the
# fastest, with the grid's and the device's bytes and the upload time (--stats-json).
#
#   bench/grid_size_bench.sh DIR [BACKEND [VOXEL_SIZE ...]]   (defaults: cuda, 0.02 0.0022)
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: bench/grid_size_bench.sh DIR [BACKEND [VOXEL_SIZE ...]]" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
source "$root/bench/fastest.sh"
dir=$1
backend=${2:-cuda}
shift $(($# > 1 ? 2 : 1))
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(0.02 0.0022)
rounds=${ROUNDS:-3}
mkdir -p "$dir"
cat >"$dir/smooth.json" <<'EOF'
{"density": {"type": "noise", "center": [0, 0, 0], "radii": [1.4, 0.75, 1.0], "density": 1.0,
             "frequency": 1.3, "octaves": 2, "lacunarity": 2.0, "gain": 0.5, "amplitude": 0.6,
             "threshold": 0.1, "warp": 0.0, "seed": 7}}
EOF
for v in "${sizes[@]}"; do
  grid=$dir/smooth-$v
  if [ ! -f "$grid.nvdb" ]; then
    start=$(date +%s.%N)
    "$vdbmarch" bake "$dir/smooth.json" "$grid.vdb" --voxel-size "$v" -q
    "$vdbmarch" convert "$grid.vdb" "$grid.nvdb" >/dev/null
    echo "smooth-$v: baked and converted in $(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f", b - a}') s" >&2
    rm -f "$grid.vdb"
  fi
  for ((r = 0; r < rounds; ++r)); do
    "$vdbmarch" render "$grid.nvdb" -o "$dir/out.exr" --res 1920x1080 --steps 100 --shadow-steps 10 \
      --backend "$backend" -q --stats-json "$dir/run.json"
    keep_fastest "$v" "$dir/run.json" "$dir"
  done
done
echo "$backend, 1920x1080, 100 steps, 10 shadow steps, 1 light, fastest of $rounds; $(nproc) cores."
echo
echo "| voxel size | active voxels | NanoVDB MiB | device MiB | upload s | render s | G samples/s |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for v in "${sizes[@]}"; do
  voxels=$("$vdbmarch" info "$dir/smooth-$v.nvdb" 2>/dev/null | awk '/^  active/{print $2; exit}')
  python3 - "$dir/$v.json" "$v" "$voxels" <<'EOF'
import json, sys
j = json.load(open(sys.argv[1]))
print("| %s | %s | %.0f | %.0f | %.3f | %.4f | %.2f |" % (
    sys.argv[2], sys.argv[3], j["load"]["grid_bytes"] / 2**20, j.get("device_bytes", 0) / 2**20,
    j["setup_seconds"], j["seconds"], j["samples_per_second"] / 1e9))
EOF
done
