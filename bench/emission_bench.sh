#!/usr/bin/env bash
# What emission costs: data/scenes/fireball.json (a temperature noise field) and
# data/scenes/fire_grid.json (a temperature grid) rendered with their emission as it is, as a
# uniform 1500 K blackbody, and without emission, each with its one light and without it. The
# table holds the render's seconds (the fastest of ROUNDS, default 5, taken in turns), the
# kernel's terms and the sample counts, as --stats-json reports them.
#
#   bench/emission_bench.sh [WxH] [BACKEND]     (default 240x180 cpu; build/cli/vdbmarch)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
res=${1:-240x180}
backend=${2:-cpu}
rounds=${ROUNDS:-5}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
names=("fireball: temperature field, 1 light" "fireball: uniform 1500 K, 1 light"
       "fireball: no emission, 1 light" "fireball: temperature field, no light"
       "fireball: uniform 1500 K, no light" "fire grid: temperature grid, 1 light"
       "fire grid: no emission, 1 light" "fire grid: temperature grid, no light")
python3 - "$root/data/scenes" "$tmp" <<'PY'
import json, os, sys
scenes, tmp = sys.argv[1], sys.argv[2]
def variant(name, out, emission="keep", lights=True):
    scene = json.load(open(os.path.join(scenes, name)))
    if "file" in scene.get("density", {}):
        scene["density"]["file"] = os.path.join(scenes, scene["density"]["file"])
    if emission is None:
        scene["medium"].pop("emission", None)
    elif emission != "keep":
        scene["medium"]["emission"] = emission
    if not lights:
        scene["lights"] = []
    json.dump(scene, open(os.path.join(tmp, out), "w"))
uniform = {"temperature": 1500, "intensity": 0.5}
for i, (name, emission, lights) in enumerate([
        ("fireball.json", "keep", True), ("fireball.json", uniform, True),
        ("fireball.json", None, True), ("fireball.json", "keep", False),
        ("fireball.json", uniform, False), ("fire_grid.json", "keep", True),
        ("fire_grid.json", None, True), ("fire_grid.json", "keep", False)]):
    variant(name, f"{i}.scene.json", emission, lights)
PY
source "$root/bench/fastest.sh"
for ((r = 0; r < rounds; ++r)); do
  for i in "${!names[@]}"; do
    "$vdbmarch" render "$tmp/$i.scene.json" -o "$tmp/x.exr" --res "$res" --backend "$backend" -q \
      --stats-json "$tmp/s.json"
    keep_fastest "$i" "$tmp/s.json" "$tmp"
  done
done
device=$(python3 -c "import json; print(json.load(open('$tmp/0.json'))['device'])")
echo "$res, $backend: $device; fastest of $rounds"
echo
echo "| scene | terms | seconds | density samples | shadow samples |"
echo "| --- | --- | --- | --- | --- |"
for i in "${!names[@]}"; do
  python3 - "$tmp/$i.json" "${names[$i]}" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
terms = s.get("terms", "")
terms = ", ".join(terms) if isinstance(terms, list) else terms
print(f"| {sys.argv[2]} | {terms} | {s['seconds']:.3f} | {s['density_samples']} | {s['shadow_samples']} |")
PY
done
