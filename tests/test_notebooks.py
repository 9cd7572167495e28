"""The notebooks in notebooks/: stored without outputs, public API only, and they run.

Each notebook is executed with nbclient in a fresh kernel, with ``SB3_UAV_NOTEBOOK_FAST=1``
shrinking its budgets (slow: minutes on two cores). The default suite checks instead that
every name a notebook imports exists, which catches a renamed or moved API at once.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    import nbformat

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
# A private name: imported (``import _x``, ``from m import _x``) or reached as an attribute.
PRIVATE = re.compile(r"(\bimport\s+_\w|\bimport\s+\(?[^#\n]*,\s*_\w|\.\_[a-z]\w*)")


def code_cells(notebook: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def read(path: Path) -> nbformat.NotebookNode:
    import nbformat

    return nbformat.read(path, as_version=4)


def imported_names(source: str) -> list[tuple[str, str | None]]:
    """``(module, name)`` of each ``from module import name`` and ``(module, None)`` of each
    ``import module`` in a cell's source (IPython's ``%`` and ``!`` lines left out)."""
    python = "\n".join(
        line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))
    )
    found: list[tuple[str, str | None]] = []
    for node in ast.walk(ast.parse(python)):
        if isinstance(node, ast.ImportFrom):
            found += [(node.module, alias.name) for alias in node.names]
        elif isinstance(node, ast.Import):
            found += [(alias.name, None) for alias in node.names]
    return found


def test_the_notebooks_are_there():
    assert {path.name for path in NOTEBOOKS} >= {"quickstart.ipynb", "results.ipynb"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_stored_without_outputs_and_with_public_api_only(path):
    import nbformat

    notebook = read(path)
    nbformat.validate(notebook)
    for cell in code_cells(notebook):
        assert cell.outputs == [], f"{path.name}: a cell was stored with outputs"
        assert cell.execution_count is None, f"{path.name}: a cell was stored executed"
        match = PRIVATE.search(cell.source)
        assert match is None, f"{path.name} uses a private name: {match.group(0)!r}"


def test_imported_names_are_found_in_a_hand_made_cell():
    source = "%matplotlib inline\nimport os\nfrom sb3_uav.envs import UAVAoIConfig, uav_aoi_v0\n"
    assert imported_names(source) == [
        ("os", None),
        ("sb3_uav.envs", "UAVAoIConfig"),
        ("sb3_uav.envs", "uav_aoi_v0"),
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_every_name_a_notebook_imports_exists(path):
    """The smoke version of test_notebook_runs: the API the notebook calls is still there."""
    imports = [pair for cell in code_cells(read(path)) for pair in imported_names(cell.source)]
    assert imports, f"{path.name} imports nothing"
    for module_name, name in imports:
        module = importlib.import_module(module_name)
        if name is not None and not hasattr(module, name):
            # ``from package import submodule``.
            importlib.import_module(f"{module_name}.{name}")


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_runs(path, monkeypatch, tmp_path):
    from nbclient import NotebookClient

    monkeypatch.setenv("SB3_UAV_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("SB3_UAV_NOTEBOOK_OUTPUT", str(tmp_path))  # not the source tree
    notebook = read(path)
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
