#!/usr/bin/env bash
# What the environment costs: data/scenes/cloud_grid.json (its two lights, single scattering,
# march estimator) rendered without an environment, with a gradient sky and with the lat-long
# map data/maps/sky.exr at 1, 4 and 16 directions per lit sample, and the map alone
# (data/scenes/cloud_grid_skymap.json), by single scattering and by paths of up to 8 bounces.
# Each configuration renders SPP (default 4) samples per pixel in passes, so that the stats
# give the image's relative noise; the table holds the render's seconds (the fastest of
# ROUNDS, default 2, taken in turns), the density samples and that noise.
#
#   bench/environment_bench.sh [WxH] [BACKEND]     (default 320x180 cpu; build/cli/vdbmarch)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
res=${1:-320x180}
backend=${2:-cpu}
rounds=${ROUNDS:-2}
spp=${SPP:-4}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
grid=$root/data/scenes/cloud_grid.json
map=$root/data/maps/sky.exr
names=("lights only" "lights + gradient sky, 1" "lights + map, 1" "lights + map, 4"
       "lights + map, 16" "map alone, 4" "map alone, path, 8 bounces, 1")
skymap=$root/data/scenes/cloud_grid_skymap.json
scenes=("$grid" "$tmp/gradient.json" "$grid" "$grid" "$grid" "$skymap" "$skymap")
flags=("" "--env-samples 1" "--env $map --env-samples 1" "--env $map --env-samples 4"
       "--env $map --env-samples 16" "" "--transport path --bounces 8 --env-samples 1")
python3 - "$grid" "$tmp/gradient.json" <<'PY'
import json, os, sys
scene = json.load(open(sys.argv[1]))
scene["density"]["file"] = os.path.join(os.path.dirname(sys.argv[1]), scene["density"]["file"])
scene["environment"] = {"gradient": {"zenith": [0.2, 0.35, 0.8], "horizon": [0.8, 0.85, 0.9]}}
json.dump(scene, open(sys.argv[2], "w"))
PY
source "$root/bench/fastest.sh"
for ((r = 0; r < rounds; ++r)); do
  for i in "${!names[@]}"; do
    # shellcheck disable=SC2086
    "$vdbmarch" render "${scenes[$i]}" -o "$tmp/x.exr" --res "$res" --backend "$backend" -q \
      --spp "$spp" --jitter --progress --stats-json "$tmp/s.json" ${flags[$i]} 2>/dev/null
    keep_fastest "$i" "$tmp/s.json" "$tmp"
  done
done
device=$(python3 -c "import json; print(json.load(open('$tmp/0.json'))['device'])")
echo "$res, $spp spp (jittered, in passes), $backend: $device"
echo
echo "| configuration | seconds | vs lights only | density samples (M) | relative noise |"
echo "| --- | --- | --- | --- | --- |"
for i in "${!names[@]}"; do
  python3 - "$tmp/$i.json" "$tmp/0.json" "${names[$i]}" <<'PY'
import json, sys
j, base = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
print("| %s | %.2f | %.2fx | %.1f | %.2f%% |" % (sys.argv[3], j["seconds"],
      j["seconds"] / base["seconds"], j["density_samples"] / 1e6, 100 * j["relative_noise"]))
PY
done
