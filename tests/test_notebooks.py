"""The notebooks: stored with outputs, in sync with ``notebooks/build_notebooks.py``, and executing cleanly.

Each notebook is executed top to bottom in a fresh kernel (nbclient); any cell error fails the
test. Notebooks 02 and 03 read the shipped checkpoints; 04 starts two small training runs.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("build_notebooks", ROOT / "notebooks" / "build_notebooks.py")
build_notebooks = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build_notebooks)
NAMES = list(build_notebooks.NOTEBOOKS)


@pytest.mark.parametrize("name", NAMES)
def test_stored_notebook_is_generated_and_executed(name):
    stored = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    fresh = build_notebooks.build(name)
    assert [(c.cell_type, c.source) for c in stored.cells] == [(c.cell_type, c.source) for c in fresh.cells], (
        f"notebooks/{name}.ipynb is out of date: run notebooks/build_notebooks.py {name[:2]}"
    )
    for cell in stored.cells:
        if cell.cell_type == "code":
            assert cell.execution_count is not None, f"{name}: a cell was stored without running"
            assert not [o for o in cell.outputs if o.output_type == "error"], f"{name}: a stored cell failed"
    images = sum("image/png" in o.get("data", {}) for c in stored.cells if c.cell_type == "code" for o in c.outputs)
    assert images >= 2, f"{name}: stored without its figures"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_notebook_executes(name):
    nb = build_notebooks.execute(build_notebooks.build(name))  # raises CellExecutionError on any error
    assert all(c.execution_count for c in nb.cells if c.cell_type == "code")
