#!/usr/bin/env bash
# Strong scaling of one frame over MPI ranks: SCENE (default data/scenes/cloud_grid.json, its
# two lights' shadow rays) at RES (default 1920x1080) with STEPS primary steps (default 1000),
# rendered by one process with one thread, then by N = each of RANKS (default "1 2 4 8 16") CPU
# ranks of one thread each; the best of ROUNDS (default 1). The table: the render's seconds (the
# stats' "seconds": first band to last), the whole run's wall seconds, the speed-up over one
# process and the parallel efficiency (speed-up / N), and how many bands each rank took.
#
#   bench/scaling_bench.sh [RES] [RANKS]     (VDBMARCH: the executable, default build/cli/vdbmarch)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
res=${1:-1920x1080}
ranks=${2:-"1 2 4 8 16"}
scene=${SCENE:-$root/data/scenes/cloud_grid.json}
steps=${STEPS:-1000}
rounds=${ROUNDS:-1}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
args=(render "$scene" --res "$res" --steps "$steps" --backend cpu --threads 1 -q -o "$tmp/x.exr")

# run NAME COMMAND...: the best of ROUNDS into $tmp/NAME.json, its wall seconds in $tmp/NAME.wall
run() {
  local name=$1; shift
  local best=
  for ((r = 0; r < rounds; ++r)); do
    local t0 t1 wall
    t0=$(date +%s.%N)
    "$@" --stats-json "$tmp/r.json"
    t1=$(date +%s.%N)
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN{print b - a}')
    if [ -z "$best" ] || awk -v a="$wall" -v b="$best" 'BEGIN{exit !(a < b)}'; then
      best=$wall
      cp "$tmp/r.json" "$tmp/$name.json"
      echo "$wall" >"$tmp/$name.wall"
    fi
  done
}

run one "$vdbmarch" "${args[@]}"
for n in $ranks; do
  run "np$n" mpirun --oversubscribe --bind-to none -np "$n" "$vdbmarch" "${args[@]}"
done
echo "$res, $steps steps, $(basename "$scene"), CPU ranks of 1 thread; $(nproc) cores: $(lscpu | sed -n 's/^Model name: *//p')"
echo
echo "| ranks | render s | wall s | speed-up | efficiency | bands per rank |"
echo "| --- | --- | --- | --- | --- | --- |"
python3 - "$tmp" $ranks <<'PY'
import json, sys
tmp, ranks = sys.argv[1], [int(n) for n in sys.argv[2:]]
one = json.load(open(f"{tmp}/one.json"))["seconds"]
wall1 = float(open(f"{tmp}/one.wall").read())
print("| 1 process | %.2f | %.2f | 1.00 | 100%% | |" % (one, wall1))
for n in ranks:
    j = json.load(open(f"{tmp}/np{n}.json"))
    wall = float(open(f"{tmp}/np{n}.wall").read())
    bands = " ".join(str(r["bands"]) for r in j.get("ranks", []))
    print("| %d | %.2f | %.2f | %.2f | %.0f%% | %s |" % (n, j["seconds"], wall, one / j["seconds"],
          100 * one / j["seconds"] / n, bands))
PY
