"""The notebooks (issue 19): stored without outputs, each executed by a Jupyter kernel (nbclient) in under 60 s.

Each notebook runs top to bottom in its own kernel, from the ``notebooks``
folder (as a user opening it there would), and must show its figures: every
cell whose last line draws a report figure (``st.report.NAME(...)``) has a
PNG among its outputs.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

FOLDER = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(FOLDER.glob("*.ipynb"))
#: the issue's five, in reading order
EXPECTED = ["01-paper.ipynb", "02-implementation.ipynb", "03-tuning.ipynb", "04-fronts.ipynb", "05-bench.ipynb"]
BUDGET_S = 60.0


def test_the_five_notebooks_are_stored_without_outputs():
    assert [p.name for p in NOTEBOOKS] == EXPECTED
    for p in NOTEBOOKS:
        nb = json.loads(p.read_text())
        for cell in nb["cells"]:
            if cell["cell_type"] == "code":
                assert cell["outputs"] == [] and cell["execution_count"] is None, p.name


def _draws_a_figure(source: str) -> bool:
    last = source.strip().splitlines()[-1]
    return last.startswith("st.report.")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes_with_its_figures_in_under_a_minute(path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("matplotlib")

    nb = nbformat.read(path, as_version=4)
    t0 = time.monotonic()
    nbclient.NotebookClient(nb, timeout=int(BUDGET_S), kernel_name="python3",
                            resources={"metadata": {"path": str(FOLDER)}}).execute()
    took = time.monotonic() - t0
    assert took < BUDGET_S, f"{path.name} took {took:.1f} s"
    code = [c for c in nb.cells if c.cell_type == "code"]
    for c in code:
        assert not [o for o in c.outputs if o.output_type == "error"], c.source
        if _draws_a_figure(c.source):
            assert any("image/png" in o.get("data", {}) for o in c.outputs), f"{path.name}: no figure from {c.source!r}"
    assert sum(_draws_a_figure(c.source) for c in code) >= 3
