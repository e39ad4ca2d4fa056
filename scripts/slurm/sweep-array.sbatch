#!/usr/bin/env bash
# One shard of a plant-sim study per task of a Slurm job array.
#
#   sbatch --array=0-$((N-1)) scripts/slurm/sweep-array.sbatch OUT_DIR plant-sim-args…
#
# Task i runs `plant-sim <args> --shard auto --out OUT_DIR/shard-<i>`:
# --shard auto reads K = SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1 and
# N = SLURM_ARRAY_TASK_COUNT. The args are a `sweep …` or `montecarlo …`
# command line without --shard/--out. scripts/slurm/submit.sh submits this
# array and the dependent merge job (scripts/slurm/merge.sbatch) together.
#SBATCH --job-name=plant-sim-shard
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
out=${1:?usage: sbatch --array=0-N-1 sweep-array.sbatch OUT_DIR plant-sim-args…}
shift
PLANT_SIM=${PLANT_SIM:-plant-sim}
exec "$PLANT_SIM" "$@" --jobs "${SLURM_CPUS_PER_TASK:-1}" --shard auto --out "$out/shard-${SLURM_ARRAY_TASK_ID}" --json >/dev/null
