#!/usr/bin/env bash
# The generalization sweep of results/generalization/: the shipped default (or --config FILE given
# as $CONFIG) on scenes it was not tuned on, one bench per variant, 3 episodes per corner
# box (12 per variant) on the held-out bench seed 201.
#
#   scripts/generalize.sh OUTDIR [VARIANT ...]      # no VARIANT: all of them
#
# Each variant writes OUTDIR/NAME.jsonl; a variant whose file has a summary line is skipped,
# so running it again resumes. BIN (default target/release/singulate), JOBS (2), EPISODES (3)
# and SEED (201) come from the environment; EXTRA adds --set overrides to every variant (the
# rows of record: EXTRA="cost.shaping.phase2_over=0", the default before the hold term).
set -euo pipefail
out=${1:?usage: scripts/generalize.sh OUTDIR [VARIANT ...]}
shift
bin=${BIN:-target/release/singulate}
jobs=${JOBS:-2}
episodes=${EPISODES:-3}
seed=${SEED:-201}
config=${CONFIG:+--config $CONFIG}
mkdir -p "$out"

# NAME|SCENARIOS|--set ... (the pallet grows with the layer so that every box stands on it).
variants=(
  "size_0.10|0,1,2,3|scene.box_size_m=0.10"
  "size_0.18|0,1,2,3|scene.box_size_m=0.18 scene.pallet_size_m=[0.38,0.38,0.14]"
  "mass_0.3|0,1,2,3|scene.box_mass_kg=0.3"
  "mass_2.0|0,1,2,3|scene.box_mass_kg=2.0"
  "friction_0.4|0,1,2,3|scene.box_friction=0.4"
  "friction_0.9|0,1,2,3|scene.box_friction=0.9"
  "layer_2x3|0,2,3,5|scene.layer_cols=3 scene.pallet_size_m=[0.44,0.30,0.14]"
  "layer_3x3|0,2,6,8|scene.layer_rows=3 scene.layer_cols=3 scene.pallet_size_m=[0.44,0.44,0.14]"
  "goal_y+0.10|0,1,2,3|scene.goal_pos_m=[0.0705,0.28,0.88]"
  "goal_y-0.10|0,1,2,3|scene.goal_pos_m=[0.0705,0.08,0.88]"
  "goal_z+0.10|0,1,2,3|scene.goal_pos_m=[0.0705,0.18,0.98]"
  "goal_z-0.10|0,1,2,3|scene.goal_pos_m=[0.0705,0.18,0.78]"
)

want=" $* "
for v in "${variants[@]}"; do
  IFS='|' read -r name scenarios sets <<<"$v"
  [[ $# -gt 0 && $want != *" $name "* ]] && continue
  file="$out/$name.jsonl"
  if [[ -f $file ]] && grep -q '"summary":true' "$file"; then
    echo "$name: done ($file)"
    continue
  fi
  args=()
  for s in $sets ${EXTRA:-}; do args+=(--set "$s"); done
  echo "$name: $bin bench $config --scenarios $scenarios --episodes $episodes --seed $seed ${args[*]}"
  # shellcheck disable=SC2086
  "$bin" bench $config --scenarios "$scenarios" --episodes "$episodes" --seed "$seed" \
    --jobs "$jobs" "${args[@]}" --out "$file"
done
