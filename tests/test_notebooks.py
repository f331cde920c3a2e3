"""The notebooks run: their code cells are executed in order (matplotlib headless, in a temp folder)."""

import json
import os
from pathlib import Path

import matplotlib
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"


@pytest.mark.parametrize("name", ["cutting.ipynb"])
def test_notebook_runs(name, tmp_path, monkeypatch):
    matplotlib.use("Agg")
    cells = json.loads((NOTEBOOKS / name).read_text())["cells"]
    code = ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]
    assert code
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__notebook__"}
    for src in code:
        exec(compile(src, f"{name}", "exec"), namespace)  # noqa: S102 - our own notebook
    assert (tmp_path / "runs" / "notebook-cutting.h5").is_file()
    assert os.path.getsize(tmp_path / "runs" / "notebook-cutting_kerf.csv") > 0
