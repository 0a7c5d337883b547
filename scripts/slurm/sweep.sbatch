#!/bin/bash
# One shard of a `singulate bench` sweep per array task: task I of an array 0..N-1 runs
# `singulate bench --shard I/N` and writes RESULTS/partI.jsonl (episodes stream to
# RESULTS/partI.jsonl.partial while it runs). merge.sbatch, submitted with
# --dependency=afterok on the array, combines the parts; submit-sweep.sh submits both.
#
#   sbatch --array=0-$((N-1)) scripts/slurm/sweep.sbatch RESULTS [BENCH FLAGS...]
#
# Takes:
#   RESULTS        the results directory (created; on a filesystem every node shares)
#   BENCH FLAGS    the sweep, as for `singulate bench` without --shard and --out, e.g.
#                  --planner ps,mppi --scenarios 0,1 --episodes 10 --seed 1
#                  --config config/x.toml --set episode.duration_s=20
#                  (relative paths resolve from the submission directory, where the job runs)
#   $SINGULATE     the binary (default: `singulate` on PATH); the same build on every node
#   $SHARDS        N, the shard count (default: the array's highest index + 1); set it when
#                  resubmitting one task alone, e.g. --array=3 --export=ALL,SHARDS=8
# --jobs (parallel episodes) defaults to the task's --cpus-per-task. In modeled timing the
# results do not depend on it, nor on the node's cores (timing.modeled_workers fixes the
# modeled machine), so the merged table equals a local unsharded run.
#SBATCH --job-name=singulate-sweep
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "sweep.sbatch: not an array task (submit with sbatch --array=0-N)" >&2
  exit 2
fi
if [ "$#" -lt 1 ]; then
  echo "sweep.sbatch: usage: sbatch --array=0-N sweep.sbatch RESULTS [BENCH FLAGS...]" >&2
  exit 2
fi
RESULTS="$1"
shift
BIN="${SINGULATE:-singulate}"
I="$SLURM_ARRAY_TASK_ID"
N="${SHARDS:-$((SLURM_ARRAY_TASK_MAX + 1))}"
if [ "$I" -ge "$N" ]; then
  echo "sweep.sbatch: task $I is not a shard of $N (set SHARDS, or --array=0-$((N-1)))" >&2
  exit 2
fi
JOBS=()
case " $* " in
  *" --jobs "*|*" --jobs="*) ;;
  *) JOBS=(--jobs "${SLURM_CPUS_PER_TASK:-1}") ;;
esac
mkdir -p "$RESULTS"
echo "sweep.sbatch: shard $I/$N on $(hostname) -> $RESULTS/part$I.jsonl" >&2
exec "$BIN" bench "$@" "${JOBS[@]}" --shard "$I/$N" --out "$RESULTS/part$I.jsonl"
