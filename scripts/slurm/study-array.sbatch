#!/usr/bin/env bash
# One shard of a hess study per array task: submitted by submit-study.sh as
#   sbatch --array=0-(N-1) --cpus-per-task=C --time=T --mem=M study-array.sbatch HESS STUDY OUT
# The task finds its shard K/N in SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT (hess reads them
# itself); every task writes into the one shared study directory OUT. A rerun of the array
# (or of one task: sbatch --array=K ...) computes only the units still missing.
#SBATCH --job-name=hess-study
#SBATCH --ntasks=1
set -euo pipefail
hess=${1:?HESS binary}
study=${2:?study file}
out=${3:?study directory}
# one thread per allocated CPU (rayon would otherwise start one per CPU of the node)
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
echo "hess study shard ${SLURM_ARRAY_TASK_ID:-?} of ${SLURM_ARRAY_TASK_COUNT:-?} on $(hostname), ${RAYON_NUM_THREADS} thread(s)"
exec "$hess" study run "$study" --out "$out" --quiet
