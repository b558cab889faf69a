"""The submitit example on a real single-node Slurm (scripts/slurm/local-cluster.sh, as the Rust
test host-sim/tests/slurm.rs): the study's shards run as a submitit job array through the Python
API, and the merged report equals the CLI's unsharded run byte for byte. Skipped only where Slurm
is not installed (CI installs it: .ci/run)."""

import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from conftest import REPO

SBIN = os.pathsep.join([os.environ.get("PATH", ""), "/usr/sbin", "/sbin"])
NEEDED = ["slurmctld", "slurmd", "sbatch", "munged"]
missing = [t for t in NEEDED if shutil.which(t, path=SBIN) is None]

pytestmark = [
    pytest.mark.slurm,
    pytest.mark.skipif(bool(missing), reason=f"Slurm not installed (missing {missing}): "
                       "scripts/slurm/local-cluster.sh install"),
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster():
    """A cluster of this test only, stopped (its own daemons, by PID) however the test ends.
    Its directory is a short one under /tmp: munged refuses pytest's deeper tmp_path (the
    socket path and the checks on its parent directories)."""
    ctld = free_port()
    slurmd = free_port()
    while slurmd == ctld:
        slurmd = free_port()
    d = Path(tempfile.mkdtemp(prefix="hess-py-slurm-"))
    env = dict(os.environ, SLURM_LOCAL_DIR=str(d), SLURM_LOCAL_CTLD_PORT=str(ctld),
               SLURM_LOCAL_SLURMD_PORT=str(slurmd), SLURM_CONF=str(d / "etc/slurm.conf"),
               PATH=SBIN)
    for k in ("SLURM_ARRAY_TASK_ID", "SLURM_JOB_ID"):
        env.pop(k, None)
    script = REPO / "scripts/slurm/local-cluster.sh"
    p = subprocess.run([str(script), "start"], env=env, capture_output=True, text=True)
    if p.returncode != 0:
        log = d / "log" / "munged.log"
        extra = log.read_text() if log.exists() else ""
        subprocess.run([str(script), "stop"], env=env, capture_output=True)
        pytest.fail(f"the cluster did not start:\n{p.stdout}\n{p.stderr}\n{extra}")
    try:
        yield env
    finally:
        subprocess.run([str(script), "stop"], env=env, capture_output=True)
        shutil.rmtree(d, ignore_errors=True)


def tree(d: Path):
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_submitit_shards_on_slurm_merge_to_the_unsharded_run(cluster, cli_bin, tmp_path):
    pytest.importorskip("submitit")
    out = tmp_path / "sharded"
    p = subprocess.run(
        [sys.executable, str(REPO / "examples/python/study_submitit.py"), "studies/smoke.toml",
         "--out", str(out), "--shards", "3", "--timeout-min", "10"],
        cwd=REPO, env=cluster, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.count("units") >= 3, p.stdout
    whole = tmp_path / "whole"
    q = subprocess.run([str(cli_bin), "study", "run", "studies/smoke.toml", "--out", str(whole),
                        "--quiet"], cwd=REPO, capture_output=True, text=True)
    assert q.returncode == 0, q.stderr
    a, b = tree(out / "report"), tree(whole / "report")
    assert a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []
