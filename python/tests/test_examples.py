"""The plotting example runs end to end and writes a PNG with the points it printed."""

import struct
import subprocess
import sys

import pytest

from conftest import REPO


def test_sc_size_sweep_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    pd = pytest.importorskip("pandas")
    png, csv = tmp_path / "sweep.png", tmp_path / "sweep.csv"
    p = subprocess.run(
        [sys.executable, str(REPO / "examples/python/sweep_sc_size.py"), "--ns", "40:100:30",
         "--out", str(png), "--csv", str(csv)],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    head = png.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", head[16:24])
    assert width > 500 and height > 200
    table = pd.read_csv(csv)
    assert list(table["sc"]) == ["40s1p", "70s1p", "100s1p"]
    # a bigger pack never loses much of the capacity-loss reduction the DP finds (Fig. 6's knee)
    assert table["capacity_loss_reduction_pct"].is_monotonic_increasing
