#!/usr/bin/env bash
# The render command over MPI ranks against one process (CTest runs each case):
#   frame     three ranks render a frame bit for bit as one process does (two scenes)
#   sequence  three ranks render a sequence as one process does; --resume keeps finished frames
#   bad       a scene that cannot load: one line, a non-zero exit, no output
#   killed    a rank killed mid-frame: the job fails naming the rank, no output, no temporaries
#
#   tests/mpi.sh CASE VDBMARCH DATA_DIR
set -uo pipefail
case=$1 vdbmarch=$2 data=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# Open MPI refuses root unless told; CI runs as root. --oversubscribe: 3 ranks on 2 cores.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mpi=(mpirun --oversubscribe -np 3 "$vdbmarch" render)
fail() { echo "FAILED: $*"; exit 1; }
# The same pixels, bit for bit (the headers differ: they say each run's device and time).
same() {
  local d; d=$("$vdbmarch" compare "$1" "$2" | head -1)
  [[ $d == "rmse 0 max 0 "* ]] || fail "$2 differs from $1 ($d)"
}

case $case in
frame)
  for args in "$data/scenes/cloud_grid.json --spp 2 --jitter" \
              "$data/scenes/cloud_grid_sky.json --transport path --bounces 4"; do
    # shellcheck disable=SC2086
    "$vdbmarch" render $args --res 61x37 --backend cpu -q -o "$tmp/one.exr" || fail "one process: $args"
    # shellcheck disable=SC2086
    "${mpi[@]}" $args --res 61x37 --backend cpu -q -o "$tmp/ranks.exr" --stats-json "$tmp/s.json" ||
      fail "three ranks: $args"
    same "$tmp/one.exr" "$tmp/ranks.exr"
    grep -q '"backend": "mpi"' "$tmp/s.json" || fail "the stats do not say mpi"
    [ "$(grep -c '"rank":' "$tmp/s.json")" -eq 3 ] || fail "the stats do not list three ranks"
  done
  ;;
sequence)
  scene=$data/scenes/cloud_grid.json
  "$vdbmarch" render "$scene" --res 48x27 --backend cpu -q --frames 1-5 -o "$tmp/one.%04d.exr" ||
    fail "one process"
  "${mpi[@]}" "$scene" --res 48x27 --backend cpu -q --frames 1-5 -o "$tmp/ranks.%04d.exr" ||
    fail "three ranks"
  for f in 1 2 3 4 5; do same "$tmp/one.000$f.exr" "$tmp/ranks.000$f.exr"; done
  rm "$tmp/ranks.0003.exr"
  out=$("${mpi[@]}" "$scene" --res 48x27 --backend cpu --frames 1-5 --resume -o "$tmp/ranks.%04d.exr" 2>&1) ||
    fail "resume: $out"
  echo "$out" | grep -q "5 frames over 3 ranks: 1 rendered, 4 kept" || fail "resume said: $out"
  same "$tmp/one.0003.exr" "$tmp/ranks.0003.exr"
  ;;
bad)
  out=$("${mpi[@]}" "$tmp/missing.json" -o "$tmp/x.exr" 2>&1) && fail "a missing scene rendered"
  [ "$(echo "$out" | grep -c '^vdbmarch:')" -eq 1 ] || fail "not one line: $out"
  echo "$out" | grep -q "^vdbmarch: $tmp/missing.json: cannot open the file$" || fail "said: $out"
  [ -e "$tmp/x.exr" ] && fail "an output was written"
  ;;
killed)
  # Long enough (no roulettes, 16 samples a pixel) that the kill always lands mid-frame; the
  # kill ends the job at once, so its length costs nothing.
  "${mpi[@]}" "$data/scenes/cloud_grid.json" --res 1280x720 --spp 16 --roulette 0 --shadow-roulette 0 \
    --backend cpu -q -o "$tmp/k.exr" >"$tmp/log" 2>&1 &
  job=$!
  # Rank 1, once it renders: its process has OMPI_COMM_WORLD_RANK=1 in its environment, and
  # its parent (Open MPI's launcher) has not; the grid readers it forks have both.
  rank1() { tr '\0' '\n' <"/proc/$1/environ" 2>/dev/null | grep -qx 'OMPI_COMM_WORLD_RANK=1'; }
  victim=
  for _ in $(seq 100); do
    for p in $(pgrep -f "$vdbmarch render" || true); do
      rank1 "$p" && ! rank1 "$(ps -o ppid= -p "$p" | tr -d ' ')" && victim=$p
    done
    [ -n "$victim" ] && break
    sleep 0.1
  done
  [ -n "$victim" ] || fail "rank 1 never started"
  sleep 1
  kill -0 "$job" 2>/dev/null || fail "the job ended before rank 1 could be killed: $(cat "$tmp/log")"
  kill -9 "$victim"
  wait "$job" && fail "the job succeeded with a rank killed"
  grep -q "rank 1 .*signal 9" "$tmp/log" || fail "the failure does not name rank 1: $(cat "$tmp/log")"
  [ -z "$(ls -A "$tmp" | grep -v '^log$')" ] || fail "left behind: $(ls -A "$tmp")"
  ;;
*) echo "usage: tests/mpi.sh frame|sequence|bad|killed VDBMARCH DATA_DIR" >&2; exit 2 ;;
esac
echo "mpi $case: ok"
