#!/usr/bin/env bash
# Submits a sharded sweep: an array of N sweep.sbatch tasks, then merge.sbatch with
# --dependency=afterok on the array. Prints the two job ids, one `name=id` a line:
#   sweep=1234
#   merge=1235
# and when the merge is done RESULTS/all.jsonl and RESULTS/table.md hold the result.
#
#   scripts/slurm/submit-sweep.sh N RESULTS [BENCH FLAGS...]
#
# Takes:
#   N             the shard count (array tasks 0..N-1)
#   RESULTS       a new or empty results directory (refused if it holds parts already)
#   BENCH FLAGS   passed to every shard (see sweep.sbatch)
#   $SINGULATE    the binary (default: `singulate` on PATH), exported to the jobs
#   $SBATCH_ARGS  extra sbatch options for both submissions (word-split), e.g.
#                 "--partition=cpu --cpus-per-task=4 --time=02:00:00"
# Jobs run in the current directory (relative --config paths resolve from it).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ "$#" -lt 2 ] || ! [[ "$1" =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: submit-sweep.sh N RESULTS [BENCH FLAGS...]" >&2
  exit 2
fi
N="$1"
RESULTS="$2"
shift 2
mkdir -p "$RESULTS"
shopt -s nullglob
old=("$RESULTS"/part*.jsonl "$RESULTS"/all*.jsonl)
if [ "${#old[@]}" -gt 0 ]; then
  echo "submit-sweep.sh: $RESULTS already holds results (${old[0]}); use a new directory" >&2
  exit 1
fi
# shellcheck disable=SC2086
sweep=$(sbatch --parsable ${SBATCH_ARGS:-} --array="0-$((N - 1))" \
  --output="$RESULTS/slurm-sweep-%A_%a.out" \
  "$HERE/sweep.sbatch" "$RESULTS" "$@")
sweep="${sweep%%;*}"
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_ARGS:-} --dependency="afterok:$sweep" \
  --kill-on-invalid-dep=yes --output="$RESULTS/slurm-merge-%j.out" \
  "$HERE/merge.sbatch" "$RESULTS" "$N")
merge="${merge%%;*}"
echo "sweep=$sweep"
echo "merge=$merge"
