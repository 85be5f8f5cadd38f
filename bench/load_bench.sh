#!/usr/bin/env bash
# Time to first pixel on one grid: the whole run of `vdbmarch render` (process start, load,
# render, EXR write) on the .vdb and on its .nvdb, on huge pages and on 4 KiB pages, against
# `vdb_render` on the same file, camera and resolution. Each configuration runs ROUNDS times
# (default 5), in turns; the table gives the fastest wall time and its peak memory, and
# vdbmarch's load phases (--stats-json) of that run.
#
#   bench/load_bench.sh GRID.vdb [WxH]      (default 64x36; build/cli/vdbmarch must exist)
#
# LOAD_CSV=FILE appends the rows to FILE as CSV (active_voxels,run,wall_seconds,
# load_seconds,peak_mib; a header where FILE is new), which `vdbmarch chart` draws.
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: bench/load_bench.sh GRID.vdb [WxH]" >&2; exit 2; }
root=$(cd "$(dirname "$0")/.." && pwd)
vdbmarch=${VDBMARCH:-$root/build/cli/vdbmarch}
grid=$(realpath "$1")
res=${2:-64x36}
rounds=${ROUNDS:-5}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$vdbmarch" convert "$grid" "$tmp/grid.nvdb" >/dev/null 2>&1
voxels=$("$vdbmarch" info "$grid" 2>/dev/null | awk '/^  active/{print $2; exit}')
declare -A best peak json
configs=(vdb_render vdb nvdb vdb-4k nvdb-4k)
for ((r = 0; r < rounds; ++r)); do
  for c in "${configs[@]}"; do
    file=$grid; [[ $c == nvdb* ]] && file=$tmp/grid.nvdb
    env=(); [[ $c == *-4k ]] && env=(VDBMARCH_SMALL_PAGES=1)
    if [ "$c" = vdb_render ]; then
      cmd=(vdb_render "$grid" "$tmp/v.exr" -res "$res")
    else
      cmd=(env "${env[@]}" "$vdbmarch" render "$file" -o "$tmp/m.exr" --res "$res" --backend cpu -q
           --stats-json "$tmp/$c.json.new")
    fi
    /usr/bin/time -f "%e %M" -o "$tmp/time" "${cmd[@]}" >/dev/null 2>&1
    read -r wall kb <"$tmp/time"
    if [ -z "${best[$c]:-}" ] || awk -v a="$wall" -v b="${best[$c]}" 'BEGIN{exit !(a < b)}'; then
      best[$c]=$wall; peak[$c]=$kb
      [ "$c" != vdb_render ] && mv "$tmp/$c.json.new" "$tmp/$c.json"
    fi
  done
done
phase() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); l=j['load']; print('%.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.1f' % (j['load_seconds'], l['validate_seconds'], l['read_seconds'], l['sanitize_seconds'], l['convert_seconds'], l['tables_seconds'], (l['grid_bytes']+l['majorant_bytes']+l['brick_bytes'])/2**20))" "$1"; }
echo "Grid $(basename "$grid") ($(du -m "$grid" | cut -f1) MB, ${voxels:-?} active voxels), ${res}, $(nproc) threads, fastest of $rounds."
echo
echo "| run | wall s | peak MiB | load s | validate | read | sanitize | convert | tables | grid + tables MiB |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for c in "${configs[@]}"; do
  name=$c
  case $c in
    vdb) name="vdbmarch .vdb" ;; nvdb) name="vdbmarch .nvdb" ;;
    vdb-4k) name="vdbmarch .vdb, 4 KiB pages" ;; nvdb-4k) name="vdbmarch .nvdb, 4 KiB pages" ;;
  esac
  if [ "$c" = vdb_render ]; then
    echo "| vdb_render | ${best[$c]} | $((peak[$c] / 1024)) | - | - | - | - | - | - | - |"
  else
    echo "| $name | ${best[$c]} | $((peak[$c] / 1024)) | $(phase "$tmp/$c.json") |"
  fi
done
if [ -n "${LOAD_CSV:-}" ]; then
  [ -s "$LOAD_CSV" ] || echo "active_voxels,run,wall_seconds,load_seconds,peak_mib" >"$LOAD_CSV"
  for c in "${configs[@]}"; do
    load=""
    [ "$c" != vdb_render ] &&
      load=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['load_seconds'])" "$tmp/$c.json")
    echo "$voxels,$c,${best[$c]},$load,$((peak[$c] / 1024))" >>"$LOAD_CSV"
  done
fi
