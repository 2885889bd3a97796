"""The notebooks in notebooks/ run end to end in quick mode (LIPMJAX_QUICK=1) and are stored
without outputs.

Each notebook is executed with nbclient on the ``python3`` kernel of the running interpreter
(the venv's), in a scratch working directory. Budgets are per notebook and come from cold runs
on a 2-core CPU shared with other work (compilation dominates: about 1 minute for the MJX
rollout alone), with about a factor 2 of slack.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"

# name -> wall-clock budget [s] of the whole notebook (measured cold, quick mode: about 35 s,
# 30 s and 90 s).
NOTEBOOKS = {
    "01_paper_figures.ipynb": 150,
    "02_compare_methods.ipynb": 150,
    "03_rigid_vs_point_mass.ipynb": 300,
}
# [s] nbclient's limit for one cell (the slowest cell is the MJX compilation of notebook 03).
CELL_TIMEOUT = 280


def _outputs_text(nb) -> str:
    parts = []
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if "text" in out:
                parts.append(out["text"])
            for key in ("text/plain",):
                if key in out.get("data", {}):
                    parts.append(out["data"][key])
    return "\n".join(parts)


@pytest.mark.parametrize("name", sorted(NOTEBOOKS))
def test_stored_without_outputs(name):
    """Committed notebooks hold no outputs and start with a markdown cell stating the question."""
    path = NOTEBOOK_DIR / name
    text = path.read_text()
    assert "output_type" not in text, f"{name} holds outputs: strip them before committing"
    nb = nbformat.reads(text, as_version=4)
    nbformat.validate(nb)
    first = nb.cells[0]
    assert first.cell_type == "markdown" and "Question" in first.source, (
        f"{name}: the first cell must be markdown saying what question the notebook answers")
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.execution_count is None, f"{name}: execution counts are stored"
    assert json.loads(text)["metadata"]["kernelspec"]["name"] == "python3"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(NOTEBOOKS))
def test_notebook_executes(name, tmp_path, monkeypatch):
    """Executes in quick mode within its budget, with no error in any cell."""
    budget = NOTEBOOKS[name]
    monkeypatch.setenv("LIPMJAX_QUICK", "1")
    # the kernels inherit the session's persistent compilation cache (conftest.py)
    nb = nbformat.read(NOTEBOOK_DIR / name, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    t0 = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - t0
    assert elapsed < budget, f"{name} took {elapsed:.0f} s, budget {budget} s"
    text = _outputs_text(nb)
    assert "QUICK mode" in text, f"{name} did not pick up LIPMJAX_QUICK=1"
    if name.startswith("03"):
        # the rigid-body part really ran (MJX on CPU at quick size): no part of it was skipped
        assert "labels agree" in text and "SKIPPED" not in text, text[-2000:]
