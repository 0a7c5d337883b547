#!/usr/bin/env bash
# Automated tuning over seeds: runs `singulate bench` for each variant (a list of --set
# overrides) on the given scenarios and seeds, and prints one summary row per variant.
# Usage: scripts/tune.sh OUTDIR "SCENARIOS" EPISODES VARIANT...   where VARIANT is
#   name:key=value;key=value   e.g.  overhang20:cost.shaping.overhang=20
set -euo pipefail
out=$1; scen=$2; eps=$3; shift 3
mkdir -p "$out"
bin=${SINGULATE:-target/release/singulate}
for v in "$@"; do
  name=${v%%:*}; sets=${v#*:}
  args=()
  if [ -n "$sets" ] && [ "$sets" != "$name" ]; then
    IFS=';' read -ra kv <<< "$sets"
    for s in "${kv[@]}"; do args+=(--set "$s"); done
  fi
  "$bin" bench --scenarios "$scen" --episodes "$eps" --jobs 2 --seed 1 -q "${args[@]}" --out "$out/$name.jsonl" > "$out/$name.md" 2> "$out/$name.err" || { echo "$name failed"; continue; }
  printf '%-16s %s\n' "$name" "$(tail -n 1 "$out/$name.md")"
done
