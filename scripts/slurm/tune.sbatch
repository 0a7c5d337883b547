#!/bin/bash
# A `singulate tune` run spread over array tasks sharing one results directory: task I of
# an array 0..N-1 runs `singulate tune --shard I/N --out RESULTS`, evaluates trial i of
# every generation with i mod N = I, appends it to RESULTS/trials.shardIofN.jsonl, and waits
# for the other tasks' trials of the generation before the next. Every task ends with the
# same best trial (printed on its output) and writes the same RESULTS/best.toml.
#
#   sbatch --array=0-$((N-1)) scripts/slurm/tune.sbatch RESULTS [TUNE FLAGS...]
#
# Takes:
#   RESULTS      the tuning directory (on a filesystem every node shares)
#   TUNE FLAGS   the run, as for `singulate tune` without --shard and --out, e.g.
#                --param planner.sigma1=0.02:0.04 --trials 48 --episodes 2 --scenarios 0,1
#                (every task must get the same flags: a task with others is refused)
#   $SINGULATE   the binary (default: `singulate` on PATH)
#   $SHARDS      N (default: the array's highest index + 1); set it when resubmitting one
#                task alone: sbatch --array=1 --export=ALL,SHARDS=2 tune.sbatch RESULTS ...
# All N tasks must be able to run at once (a running task waits for the others' trials).
# A cancelled or failed task is resumed by submitting it again: it keeps its logged trials
# (a line cut short is dropped) and evaluates only the missing ones, and the run ends with
# the trials and best of an uninterrupted run (modeled timing: trials are deterministic).
#SBATCH --job-name=singulate-tune
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "tune.sbatch: not an array task (submit with sbatch --array=0-N)" >&2
  exit 2
fi
if [ "$#" -lt 1 ]; then
  echo "tune.sbatch: usage: sbatch --array=0-N tune.sbatch RESULTS [TUNE FLAGS...]" >&2
  exit 2
fi
RESULTS="$1"
shift
BIN="${SINGULATE:-singulate}"
I="$SLURM_ARRAY_TASK_ID"
N="${SHARDS:-$((SLURM_ARRAY_TASK_MAX + 1))}"
if [ "$I" -ge "$N" ]; then
  echo "tune.sbatch: task $I is not a shard of $N (set SHARDS, or --array=0-$((N-1)))" >&2
  exit 2
fi
JOBS=()
case " $* " in
  *" --jobs "*|*" --jobs="*) ;;
  *) JOBS=(--jobs "${SLURM_CPUS_PER_TASK:-1}") ;;
esac
mkdir -p "$RESULTS"
echo "tune.sbatch: shard $I/$N on $(hostname), log in $RESULTS" >&2
exec "$BIN" tune "$@" "${JOBS[@]}" --shard "$I/$N" --out "$RESULTS"
