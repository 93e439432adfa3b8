"""The classroom notebooks under lectures/ run top to bottom and carry no outputs.

Jupyter is not a dependency: each notebook is parsed as JSON (nbformat 4)
and its code cells are executed in order in one namespace, as a kernel
would, with the Agg backend and a temporary working directory.  A cell that
raises (including a failing ``assert`` in the notebook) fails the test.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

LECTURES = Path(__file__).resolve().parent.parent / "lectures"
NOTEBOOKS = sorted(LECTURES.glob("*.ipynb"))


def _load(nb: Path) -> dict:
    return json.loads(nb.read_text(encoding="utf-8"))


def _source(cell: dict) -> str:
    src = cell["source"]
    return "".join(src) if isinstance(src, list) else src


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks found in {LECTURES}"


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_layout_and_no_outputs(nb: Path):
    doc = _load(nb)
    assert doc["nbformat"] == 4
    assert doc["metadata"]["kernelspec"]["name"] == "python3"
    kinds = {cell["cell_type"] for cell in doc["cells"]}
    assert {"markdown", "code"} <= kinds
    for i, cell in enumerate(doc["cells"]):
        assert cell["cell_type"] in ("markdown", "code", "raw"), f"cell {i}"
        if cell["cell_type"] == "code":
            assert cell.get("outputs") == [], f"{nb.name} cell {i} has stored outputs"
            assert cell.get("execution_count") is None, f"{nb.name} cell {i} has a count"
        assert "attachments" not in cell, f"{nb.name} cell {i} has attachments"


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(nb: Path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    ns: dict = {"__name__": "__main__"}
    cells = list(enumerate(_load(nb)["cells"]))  # i: position among all cells
    code = [(i, c) for i, c in cells if c["cell_type"] == "code"]
    assert code, f"{nb.name} has no code cells"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, cell in code:
            src = _source(cell)
            assert not any(
                line.lstrip().startswith(("%", "!")) for line in src.splitlines()
            ), f"{nb.name} cell {i} uses IPython magics or shell escapes"
            exec(compile(src, f"{nb.name}:cell{i}", "exec"), ns)
