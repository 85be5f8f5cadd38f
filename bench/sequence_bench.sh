#!/usr/bin/env bash
# Frames per second of a grid sequence, with each frame loaded (and, on a CUDA device, uploaded)
# while the one before renders (the default) and with --no-load-ahead (each frame loaded after
# the one before is written). The sequence is FRAMES copies of one grid file (each frame loads
# and renders the same work); the two configurations run ROUNDS times (default 3) in turns, and
# the table gives the fastest whole run of each, with the median frame's render, its upload and
# the time its render waited for its own set-up (--stats-json; the last two on cuda only). SPP (default the scene's) sets the
# samples per pixel, and with them how long a frame renders against how long it loads.
#
#   bench/sequence_bench.sh GRID [WxH [BACKEND]]   (defaults 320x180, cpu; FRAMES default 8)
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: bench/sequence_bench.sh GRID [WxH [BACKEND]]" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
grid=$(realpath "$1")
res=${2:-320x180}
backend=${3:-cpu}
frames=${FRAMES:-8}
rounds=${ROUNDS:-3}
spp=(); [ -n "${SPP:-}" ] && spp=(--spp "$SPP")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
ext=${grid##*.}
for ((f = 1; f <= frames; ++f)); do ln -s "$grid" "$(printf "%s/g.%04d.%s" "$tmp" "$f" "$ext")"; done
# One frame alone: its load and render times.
"$vdbmarch" render "$tmp/g.0001.$ext" -o "$tmp/one.exr" --res "$res" --backend "$backend" -q \
  "${spp[@]}" --stats-json "$tmp/one.json"
# The median frame's seconds, upload_seconds and setup_seconds, and the frames uploaded ahead, of
# the last run.
frame_stats() {
  python3 - "$tmp" <<'EOF'
import glob, json, statistics, sys
runs = [json.load(open(f)) for f in sorted(glob.glob(sys.argv[1] + "/s.*.json"))]
median = lambda key: statistics.median(r[key] for r in runs)
if "upload_seconds" not in runs[0]:
    print("%.3f - - -" % median("seconds"))
else:
    print("%.3f %.3f %.3f %d" % (median("seconds"), median("upload_seconds"),
                                 median("setup_seconds"), sum(r["uploaded_ahead"] for r in runs)))
EOF
}
declare -A best stats
for ((r = 0; r < rounds; ++r)); do
  for c in ahead serial; do
    flag=(); [ "$c" = serial ] && flag=(--no-load-ahead)
    rm -f "$tmp"/o.*.exr "$tmp"/s.*.json
    start=$(date +%s.%N)
    "$vdbmarch" render "$tmp/g.%04d.$ext" --frames "1-$frames" -o "$tmp/o.%04d.exr" --res "$res" \
      --backend "$backend" -q "${spp[@]}" "${flag[@]}" --stats-json "$tmp/s.%04d.json"
    wall=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN{printf "%.3f", b - a}')
    if [ -z "${best[$c]:-}" ] || awk -v a="$wall" -v b="${best[$c]}" 'BEGIN{exit !(a < b)}'; then
      best[$c]=$wall
      stats[$c]=$(frame_stats)
    fi
  done
done
read -r load render device < <(python3 -c "import json; j=json.load(open('$tmp/one.json')); print('%.3f %.3f %s' % (j['load_seconds'], j['seconds'], j['device'].replace(' ', '_')))")
echo "$(basename "$grid") x $frames frames, $res${SPP:+, $SPP spp}, backend $backend (${device//_/ }), $(nproc) cores;"
echo "one frame alone: load ${load} s, render ${render} s. Fastest of $rounds runs each."
echo
echo "| frames loaded | whole run s | frames/s | median render s | median upload s | median set-up at the render s | uploaded ahead |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for c in ahead serial; do
  name="while the one before renders"; [ "$c" = serial ] && name="after the one before (--no-load-ahead)"
  read -r render upload setup ahead <<<"${stats[$c]}"
  [ "$ahead" != - ] && ahead="$ahead of $frames"
  printf "| %s | %.2f | %.2f | %s | %s | %s | %s |\n" "$name" "${best[$c]}" \
    "$(awk -v n="$frames" -v t="${best[$c]}" 'BEGIN{print n / t}')" "$render" "$upload" "$setup" "$ahead"
done
