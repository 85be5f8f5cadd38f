#!/usr/bin/env bash
# Load time against grid size: bakes data/scenes/cloud.json at several voxel sizes (about 1 M to
# 100 M active voxels) into DIR (kept, so that a second run skips the bakes) and runs
# bench/load_bench.sh on each, printing one table per grid (the 108 M voxel bake, 0.0024, took
# 15 min on 2 cores).
#
#   bench/load_sweep.sh DIR [VOXEL_SIZE ...]   (default 0.0125 0.006 0.004 0.0037 0.0024)
#
# The rows also go to DIR/load.csv (written anew), and its chart to DIR/load.svg.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: bench/load_sweep.sh DIR [VOXEL_SIZE ...]" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
dir=$1
shift
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(0.0125 0.006 0.004 0.0037 0.0024)
mkdir -p "$dir"
rm -f "$dir/load.csv"
for v in "${sizes[@]}"; do
  grid=$dir/cloud-$v.vdb
  [ -f "$grid" ] || "$vdbmarch" bake "$root/data/scenes/cloud.json" "$grid" --voxel-size "$v" -q
  echo "### voxel size $v"
  echo
  LOAD_CSV=$dir/load.csv ROUNDS=${ROUNDS:-3} "$root/bench/load_bench.sh" "$grid"
  echo
done
"$vdbmarch" chart "$dir/load.csv" -o "$dir/load.svg"
