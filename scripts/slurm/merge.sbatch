#!/bin/bash
# Merges the parts of a sweep.sbatch array: `singulate bench merge RESULTS/part*.jsonl`
# writes RESULTS/all.jsonl (every episode, then the summary lines) and RESULTS/table.md
# (the table, also in this job's output). Submit it after the array:
#
#   sbatch --dependency=afterok:ARRAY_JOB --kill-on-invalid-dep=yes \
#     scripts/slurm/merge.sbatch RESULTS [N]
#
# (afterok: only once every task completed; with --kill-on-invalid-dep a failed task
# cancels the merge instead of leaving it pending.) submit-sweep.sh does both submissions.
# Takes:
#   RESULTS      the results directory the array wrote
#   N            the shard count: the merge fails unless exactly N parts are there
#                (default: whatever part*.jsonl files are there)
#   $SINGULATE   the binary (default: `singulate` on PATH)
#SBATCH --job-name=singulate-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail
if [ "$#" -lt 1 ]; then
  echo "merge.sbatch: usage: sbatch merge.sbatch RESULTS [N]" >&2
  exit 2
fi
RESULTS="$1"
BIN="${SINGULATE:-singulate}"
shopt -s nullglob
PARTS=("$RESULTS"/part*.jsonl)
if [ "${#PARTS[@]}" -eq 0 ]; then
  echo "merge.sbatch: no part*.jsonl in $RESULTS" >&2
  exit 1
fi
if [ -n "${2:-}" ] && [ "${#PARTS[@]}" -ne "$2" ]; then
  echo "merge.sbatch: ${#PARTS[@]} parts in $RESULTS, expected $2" >&2
  exit 1
fi
"$BIN" bench merge "${PARTS[@]}" --out "$RESULTS/all.jsonl" | tee "$RESULTS/table.md"
