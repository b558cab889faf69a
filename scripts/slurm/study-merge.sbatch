#!/usr/bin/env bash
# The merge of a hess study, submitted by submit-study.sh after the array as
#   sbatch --dependency=afterok:<array job> --kill-on-invalid-dep=yes study-merge.sbatch HESS OUT
# so it runs only if every shard succeeded (and is cancelled otherwise). It checks that every
# unit is present once with the study's fingerprint and writes OUT/report.
#SBATCH --job-name=hess-merge
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --mem=512M
#SBATCH --time=00:10:00
set -euo pipefail
hess=${1:?HESS binary}
out=${2:?study directory}
exec "$hess" study merge "$out"
