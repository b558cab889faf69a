"""Run a study's shards as Slurm jobs through submitit, then merge: the Python-API way of
`scripts/slurm/submit-study.sh`.

Each shard K/N is one task of a submitit job array calling `hess.study_run(study, out,
shard="K/N")` (the library's `hess study run --shard K/N`) into one shared study directory; once
all have finished, `hess.study_merge(out)` checks every unit and writes the report, the same
bytes an unsharded run writes. Needs a Slurm cluster reachable from here (sbatch, SLURM_CONF)
and this Python environment on its nodes; `--executor local` runs the same jobs as local
processes through submitit instead.

    python examples/python/study_submitit.py studies/smoke.toml --out results/smoke --shards 3
"""

import argparse
import json
import os
from pathlib import Path

import submitit

import hess


def run_shard(study: str, out: str, shard: str) -> dict:
    """One array task: the shard's units into the shared directory; the run report."""
    return hess.study_run(study, out, shard=shard)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", help="study file, e.g. studies/smoke.toml")
    ap.add_argument("--out", required=True, help="the study directory (shared by the shards)")
    ap.add_argument("--shards", type=int, default=2)
    ap.add_argument("--executor", choices=["slurm", "local"], default="slurm")
    ap.add_argument("--partition", default=None, help="Slurm partition (default: the cluster's)")
    ap.add_argument("--timeout-min", type=int, default=30)
    ap.add_argument("--logs", default=None, help="submitit's folder (default OUT/submitit)")
    a = ap.parse_args()

    study, out = os.path.abspath(a.study), os.path.abspath(a.out)
    logs = a.logs or os.path.join(out, "submitit")
    Path(out).mkdir(parents=True, exist_ok=True)
    if a.executor == "slurm":
        ex = submitit.SlurmExecutor(folder=logs)
        params = dict(time=a.timeout_min, cpus_per_task=1, array_parallelism=a.shards)
        if a.partition:
            params["partition"] = a.partition
        ex.update_parameters(**params)
    else:
        ex = submitit.LocalExecutor(folder=logs)
        ex.update_parameters(timeout_min=a.timeout_min)
    shards = [f"{k}/{a.shards}" for k in range(a.shards)]
    jobs = ex.map_array(run_shard, [study] * a.shards, [out] * a.shards, shards)
    print(f"submitted {len(jobs)} shard(s): {', '.join(j.job_id for j in jobs)}")
    for shard, job in zip(shards, jobs):
        r = job.result()  # re-raises a failed shard's exception here
        print(f"shard {shard}: {r['computed']} computed, {r['reused']} reused "
              f"of {r['units_in_shard']} units")
    merged = hess.study_merge(out)
    print(json.dumps(merged, indent=2))


if __name__ == "__main__":
    main()
