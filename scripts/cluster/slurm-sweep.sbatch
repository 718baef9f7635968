#!/usr/bin/env bash
# A sharded study as a Slurm job array: each task runs one shard and writes its part;
# a dependent job joins them (docs/cluster.md).
#
#   jid=$(sbatch --parsable --array=1-8 scripts/cluster/slurm-sweep.sbatch \
#           sweep -c tacrv-1972 --step "0.5 mph")
#   sbatch --dependency=afterok:$jid --wrap "collector-hil merge out/parts -o out/sweep"
#
# The arguments are the command and its flags (sweep, study, compare-rails or monte-carlo),
# without --shard: collector-hil takes the shard from SLURM_ARRAY_TASK_ID − _MIN + 1 of
# SLURM_ARRAY_TASK_COUNT, so --array=0-7 works as well as --array=1-8.
# PARTS: the shared folder the parts go to (default out/parts); COLLECTOR_HIL: the binary.
#SBATCH --job-name=collector-hil-shard
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

bin=${COLLECTOR_HIL:-collector-hil}
parts=${PARTS:-out/parts}
if [[ $# -eq 0 ]]; then
    echo "usage: sbatch --array=1-N $0 COMMAND [FLAGS…]  (sweep, study, compare-rails, monte-carlo)" >&2
    exit 2
fi
if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
    echo "$0: not a job array task (no SLURM_ARRAY_TASK_ID): submit with sbatch --array=1-N" >&2
    exit 2
fi
# rayon uses the cores Slurm gave the task, not the node's.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-${RAYON_NUM_THREADS:-}}
[[ -n $RAYON_NUM_THREADS ]] || unset RAYON_NUM_THREADS
exec "$bin" "$@" --output "$parts"
