"""The quick-start notebook (examples/python/quickstart.ipynb) runs top to bottom in a fresh
kernel with the installed package: every cell without an error, the comparison table, the plot."""

import time

import pytest

from conftest import REPO

NOTEBOOK = REPO / "examples/python/quickstart.ipynb"


def test_the_quickstart_notebook_runs():
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("matplotlib")
    pytest.importorskip("pandas")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    t0 = time.perf_counter()
    # the kernel's working directory is the repository root, as the notebook says
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(REPO)}}).execute()
    print(f"quickstart.ipynb: {time.perf_counter() - t0:.1f} s")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "\n".join(o.get("data", {}).get("text/plain", "") for o in outputs)
    assert "Cycle('cltc_p', steps=1800)" in text and "gap_to_dp_pct" in text
    assert any("image/png" in o.get("data", {}) for o in outputs), "no plot"
