#!/bin/bash
# One shard of a `launch batch` per task of a SLURM job array: task I runs shard I/N, counted
# from 0 like the array's indices, so the array must be --array=0-(N-1). submit.sh submits this
# array and, once every task has exited 0, merge.sbatch.
#
# Run from the repository root, on a file system every node mounts: each task writes
# $SWARM_OUT/shard-I, and the merge reads them all.
#
#   SWARM_LAUNCH     the launch binary                 [default: target/release/launch]
#   SWARM_OUT        where the shards and the batch go [default: out/cluster]
#   SWARM_BATCH      the batch's flags, one string     [default: BATCH below]
#
#SBATCH --job-name=swarm-shard
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

launch="${SWARM_LAUNCH:-target/release/launch}"
out="${SWARM_OUT:-out/cluster}"
# Every task runs the same batch: only --shard and --out differ between them.
BATCH=(--base scenarios/paper.toml --uavs 5,10,15,20 --seeds 0..100 --engine inproc)
if [[ -n "${SWARM_BATCH:-}" ]]; then
    read -ra BATCH <<<"$SWARM_BATCH"
fi

if [[ "${SLURM_ARRAY_TASK_MIN:-}" != 0 ]]; then
    echo "error: submit this script as a job array numbered from 0 (--array=0-N-1): shards are counted from 0" >&2
    exit 2
fi
shards="$SLURM_ARRAY_TASK_COUNT"
# --force: a task that is run again (sbatch --requeue, or a resubmission) replaces its own
# earlier shard. A shard exits 0 once its share has run, whatever the runs' statuses, so the
# merge starts; it exits 1 when interrupted and 2 on bad input.
exec "$launch" batch "${BATCH[@]}" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --shard "$SLURM_ARRAY_TASK_ID/$shards" --out "$out/shard-$SLURM_ARRAY_TASK_ID" --force --quiet
