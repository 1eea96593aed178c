#!/bin/bash
# Submits a sharded `launch batch` to SLURM: the job array of batch.sbatch (task I runs shard
# I/N) and merge.sbatch, which waits for every task to exit 0 (--dependency=afterok).
#
#   docs/cluster/submit.sh [N]      # N shards [default: 4]; run from the repository root
#
# Environment: SWARM_LAUNCH, SWARM_OUT, SWARM_BATCH (see batch.sbatch), passed on to the jobs.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
n="${1:-4}"
if ! [[ "$n" =~ ^[1-9][0-9]*$ ]]; then
    echo "error: the number of shards must be a whole number >= 1, not '$n'" >&2
    exit 2
fi
array="$(sbatch --parsable --array="0-$((n - 1))" "$here/batch.sbatch")"
array="${array%%;*}" # `jobid;cluster` on a federation
merge="$(sbatch --parsable --dependency="afterok:$array" --export="ALL,SWARM_SHARDS=$n" "$here/merge.sbatch")"
echo "shards: job array $array (0-$((n - 1))); merge: job ${merge%%;*}, after all of them"
