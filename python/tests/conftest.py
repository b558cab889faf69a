"""Shared fixtures: the repository root and the CLI binary the Python results are checked against."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# Wall-clock fields: the only keys allowed to differ between two runs.
TIMING_KEYS = {"run_time_s"}


def untimed(x):
    if isinstance(x, dict):
        return {k: untimed(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, list):
        return [untimed(v) for v in x]
    return x


def _find_cli() -> Path:
    """HESS_BIN, else the release binary of the usual target directories (scripts/python-tests
    builds it); no binary is a failure, not a skip: the CLI comparison is the point."""
    if os.environ.get("HESS_BIN"):
        return Path(os.environ["HESS_BIN"])
    candidates = []
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(Path(os.environ["CARGO_TARGET_DIR"]) / "release" / "hess")
    candidates.append(REPO / "target" / "release" / "hess")
    for c in candidates:
        if c.is_file():
            return c
    found = shutil.which("hess")
    if found:
        return Path(found)
    raise RuntimeError(
        "no hess binary: build it (cargo build --release -p host-sim) or set HESS_BIN"
    )


@pytest.fixture(scope="session")
def cli_bin() -> Path:
    return _find_cli()


class Cli:
    def __init__(self, binary: Path):
        self.binary = binary

    def run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(self.binary), *args], cwd=REPO, capture_output=True, text=True
        )

    def json(self, *args: str):
        p = self.run(*args, "--json")
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)

    def error(self, *args: str) -> str:
        """The CLI's error message for `args` (it must fail), without `error: `."""
        p = self.run(*args, "--json")
        assert p.returncode != 0, f"hess {' '.join(args)} succeeded"
        msg = p.stderr.strip()
        assert msg.startswith("error: "), msg
        return msg[len("error: "):]


@pytest.fixture(scope="session")
def cli(cli_bin) -> Cli:
    return Cli(cli_bin)


@pytest.fixture(autouse=True)
def _repo_cwd(monkeypatch):
    """Relative defaults (policies/drl-bc, firmware weights) resolve as for the CLI above."""
    monkeypatch.chdir(REPO)
