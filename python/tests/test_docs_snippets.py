"""The Python snippets of docs/PYTHON.md run as written (issue 24 item 4): every ```python block,
in order, in one fresh interpreter (the blocks build on each other: the second uses the first's
``sedan`` and ``cycle``), from an empty directory. The README links that page for the Python API."""

import re
import subprocess
import sys

from conftest import REPO


def snippets():
    text = (REPO / "docs" / "PYTHON.md").read_text(encoding="utf-8")
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_page_has_its_snippets():
    blocks = snippets()
    assert len(blocks) >= 2
    assert "hess.simulate" in blocks[0]


def test_every_python_snippet_runs_as_written(tmp_path):
    code = "\n".join(snippets())
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    # the first block's InfeasibleError branch ran and printed the CLI's message
    assert "no feasible DP trajectory" in p.stdout, p.stdout
