#!/usr/bin/env bash
# wait-job.sh JOBID [NTASKS] - wait until a Slurm job (or every task of a job array) has left the
# queue, then exit with the largest exit code of its tasks (1 for a task that failed without one:
# cancelled, timed out, out of memory, node failure). Each task's record is read with scontrol,
# which keeps finished jobs for MinJobAge (300 s by default): `sbatch --wait` can lose the exit
# code of an array task that fails early. NTASKS: the number of task records expected.
set -euo pipefail
id=${1:?usage: wait-job.sh JOBID [NTASKS]}
want=${2:-}
while [ -n "$(squeue -h -j "$id" -o %i 2>/dev/null)" ]; do sleep 0.5; done
recs=$(scontrol -o show job "$id") || { echo "wait-job.sh: job $id not found (purged? raise MinJobAge)" >&2; exit 1; }
awk -v want="$want" '
  { st=""; ec=""
    for (i = 1; i <= NF; i++) {
      if ($i ~ /^JobState=/) st = substr($i, 10)
      if ($i ~ /^ExitCode=/) ec = substr($i, 10)
    }
    n++; split(ec, a, ":")
    r = (st == "COMPLETED") ? 0 : ((a[1] + 0) > 0 ? a[1] + 0 : 1)
    if (r > m) m = r
    if (r) printf "task record %s: %s ExitCode=%s\n", $1, st, ec > "/dev/stderr" }
  END { if (want != "" && n != want) { printf "expected %d task records, saw %d\n", want, n > "/dev/stderr"; if (!m) m = 1 }
        exit m }' <<<"$recs"
