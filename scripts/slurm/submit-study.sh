#!/usr/bin/env bash
# submit-study.sh STUDY OUT [--shards N] [--cpus-per-task C] [--hess PATH] [--wait] [-- SBATCH_OPTS...]
#
# Submit a hess study to Slurm: an array of N shard tasks (resources from `hess study plan`:
# --time and --mem of the slowest shard with margins) and a merge job that runs after all of them
# succeeded (--dependency=afterok, cancelled if one fails). STUDY, its input files, OUT and the
# hess binary must be on a file system every node sees (OUT needs working flock(2) locks).
# Prints the two job ids; with --wait, waits for both and exits with the first failure's code
# (a failed shard: its exit code; then the merge is cancelled and not waited for).
# Options after `--` go to both sbatch calls (e.g. --partition=short --account=proj).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
usage() { sed -n '2,12p' "$0" >&2; exit 2; }
[ $# -ge 2 ] || usage
study=$(realpath "$1"); out=$(realpath -m "$2"); shift 2
shards=4; cpus=1; hess=${HESS:-$(command -v hess || true)}; wait=0; extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards=$2; shift 2 ;;
    --cpus-per-task) cpus=$2; shift 2 ;;
    --hess) hess=$2; shift 2 ;;
    --wait) wait=1; shift ;;
    --) shift; extra=("$@"); break ;;
    *) usage ;;
  esac
done
[ -n "$hess" ] && [ -x "$hess" ] || { echo "submit-study.sh: no hess binary (put it on PATH, set HESS or pass --hess)" >&2; exit 2; }
hess=$(realpath "$hess")
# validates the study and gives --array, --cpus-per-task, --time and --mem
read -r -a res < <("$hess" study plan "$study" --shards "$shards" --cpus-per-task "$cpus" --sbatch)
mkdir -p "$out/slurm"
array=$(sbatch --parsable "${res[@]}" --output="$out/slurm/shard-%A_%a.out" "${extra[@]}" \
  "$here/study-array.sbatch" "$hess" "$study" "$out")
array=${array%%;*}
merge=$(sbatch --parsable --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
  --output="$out/slurm/merge-%j.out" "${extra[@]}" "$here/study-merge.sbatch" "$hess" "$out")
merge=${merge%%;*}
echo "array job $array (${res[*]}), merge job $merge; logs in $out/slurm"
[ "$wait" = 1 ] || exit 0
rc=0; "$here/wait-job.sh" "$array" "$shards" || rc=$?
if [ "$rc" != 0 ]; then
  echo "submit-study.sh: a shard of array job $array failed (exit code $rc); merge job $merge is cancelled" >&2
  exit "$rc"
fi
"$here/wait-job.sh" "$merge" 1
echo "merged: $out/report"
