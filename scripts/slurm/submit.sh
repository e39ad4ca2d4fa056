#!/usr/bin/env bash
# Submits a plant-sim study as a Slurm job array of N shards and the merge
# job that waits for it; prints the merge job's id.
#
#   scripts/slurm/submit.sh N OUT_DIR sweep --scenario case1 \
#       --axis fault[0].severity=0:1:11 --axis fault[0].thruster=1:8:8 --method all
#
# PLANT_SIM (default: plant-sim on PATH) is passed to the jobs; OUT_DIR must
# be on a file system every node sees. Extra sbatch options: SBATCH_ARGS.
set -euo pipefail
n=${1:?usage: submit.sh N OUT_DIR plant-sim-args…}
out=${2:?usage: submit.sh N OUT_DIR plant-sim-args…}
shift 2
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
# shellcheck disable=SC2086
array=$(sbatch --parsable ${SBATCH_ARGS:-} --export=ALL --chdir="$out" --array=0-$((n - 1)) "$here/sweep-array.sbatch" "$out" "$@")
array=${array%%;*}
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_ARGS:-} --export=ALL --chdir="$out" --dependency=afterok:"$array" "$here/merge.sbatch" "$out")
echo "${merge%%;*}"
