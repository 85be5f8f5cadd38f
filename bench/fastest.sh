# Sourced by the benchmark scripts: keeps, per configuration, the stats of its fastest run.
#   keep_fastest I STATS.json DIR: where STATS.json's seconds beat best[I], makes them best[I]
#   and copies STATS.json to DIR/I.json.
declare -A best
keep_fastest() {
  local s
  s=$(python3 -c "import json; print(json.load(open('$2'))['seconds'])")
  if [ -z "${best[$1]:-}" ] || awk -v a="$s" -v b="${best[$1]}" 'BEGIN{exit !(a < b)}'; then
    best[$1]=$s
    cp "$2" "$3/$1.json"
  fi
}
