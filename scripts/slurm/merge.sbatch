#!/usr/bin/env bash
# The merge of a study's shards, run after the whole array succeeded
# (sbatch --dependency=afterok:<array job id>):
#
#   sbatch --dependency=afterok:$ARRAY scripts/slurm/merge.sbatch OUT_DIR
#
# Writes OUT_DIR/merged: the files of one unsharded run (exit 15 if the
# shards are not one study; then nothing is written).
#SBATCH --job-name=plant-sim-merge
#SBATCH --ntasks=1
#SBATCH --output=slurm-merge-%j.out
set -euo pipefail
out=${1:?usage: sbatch merge.sbatch OUT_DIR}
PLANT_SIM=${PLANT_SIM:-plant-sim}
exec "$PLANT_SIM" merge "$out"/shard-* --out "$out/merged"
