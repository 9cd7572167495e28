"""The notebooks in notebooks/: stored without outputs, public API only, and they run.

Each notebook is executed with nbclient in a fresh kernel, with ``SB3_UAV_NOTEBOOK_FAST=1``
shrinking its budgets to seconds.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
# A private name: imported (``import _x``, ``from m import _x``) or reached as an attribute.
PRIVATE = re.compile(r"(\bimport\s+_\w|\bimport\s+\(?[^#\n]*,\s*_\w|\.\_[a-z]\w*)")


def code_cells(notebook: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def test_the_notebooks_are_there():
    assert {path.name for path in NOTEBOOKS} >= {"quickstart.ipynb", "results.ipynb"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_stored_without_outputs_and_with_public_api_only(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    for cell in code_cells(notebook):
        assert cell.outputs == [], f"{path.name}: a cell was stored with outputs"
        assert cell.execution_count is None, f"{path.name}: a cell was stored executed"
        match = PRIVATE.search(cell.source)
        assert match is None, f"{path.name} uses a private name: {match.group(0)!r}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_runs(path, monkeypatch, tmp_path):
    monkeypatch.setenv("SB3_UAV_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("SB3_UAV_NOTEBOOK_OUTPUT", str(tmp_path))  # not the source tree
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(
        notebook,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    client.execute()
    outputs = [output for cell in code_cells(notebook) for output in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    # Every figure the notebook draws reaches the reader as an image.
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert images, f"{path.name} displayed no image"
