#!/bin/bash
# The merge of a sharded batch: the N shard folders that batch.sbatch's tasks wrote, made into
# one batch folder, $SWARM_OUT/batch, with the tables the whole batch writes. submit.sh submits
# it with --dependency=afterok on the array, so it starts once every shard has exited 0.
#
#   SWARM_SHARDS     the number of shards (submit.sh sets it)
#   SWARM_LAUNCH, SWARM_OUT as in batch.sbatch
#
#SBATCH --job-name=swarm-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%j-merge.out
set -euo pipefail

launch="${SWARM_LAUNCH:-target/release/launch}"
out="${SWARM_OUT:-out/cluster}"
n="${SWARM_SHARDS:?set SWARM_SHARDS to the number of shards (submit.sh does)}"
folders=()
for ((i = 0; i < n; i++)); do
    folders+=("$out/shard-$i")
done
# Exit 0: every run of the batch succeeded; 1: the tables are written, some run did not
# succeed (the job shows as FAILED, the results are there); 2: the shards do not make a batch.
exec "$launch" batch merge "${folders[@]}" --out "$out/batch" --force
