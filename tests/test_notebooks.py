"""Every notebook in notebooks/ runs top to bottom (short settings) and shows every figure it draws.

Notebooks read ``DOWNHOLE_QUICK=1`` to shorten their runs; the quick path
exercises the same code as the full one. The kernel runs on Jupyter's inline
backend, as a user's would (not on Agg, where nothing is ever shown), and the
test counts the Figures each cell creates: a cell that draws one must show
an image. That catches library code that switches the backend (a
``matplotlib.use("Agg")`` hides every later figure of the notebook) and
figures that are closed before the reader sees them.
"""

import json
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
INLINE = "module://matplotlib_inline.backend_inline"

# Runs first in the kernel: counts the Figures created while each cell runs (pre_run_cell opens a count).
COUNT_FIGURES = """
import matplotlib, matplotlib.figure
_figure_counts = []
_figure_init = matplotlib.figure.Figure.__init__
def _counting_init(self, *args, **kwargs):
    if _figure_counts:
        _figure_counts[-1] += 1
    _figure_init(self, *args, **kwargs)
matplotlib.figure.Figure.__init__ = _counting_init
get_ipython().events.register("pre_run_cell", lambda *args: _figure_counts.append(0))
print("BACKEND", matplotlib.get_backend())
"""
REPORT = "import json; print(json.dumps({'figures': _figure_counts[:-1], 'backend': matplotlib.get_backend()}))"


def _text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream")


def _images(cell) -> int:
    return sum("image/png" in o.get("data", {}) for o in cell.get("outputs", [])
               if o.get("output_type") in ("display_data", "execute_result"))


def _run_counting_figures(notebook, folder: Path):
    """Execute ``notebook`` on the inline backend; returns (backend at the end, [(cell, figures drawn)])."""
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    notebook.cells = ([nbformat.v4.new_code_cell(COUNT_FIGURES)] + notebook.cells
                      + [nbformat.v4.new_code_cell(REPORT)])
    client = NotebookClient(notebook, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(folder)}})
    client.execute()
    errors = [o for cell in notebook.cells if cell.cell_type == "code"
              for o in cell.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    assert "matplotlib_inline" in _text(notebook.cells[0])
    report = json.loads(_text(notebook.cells[-1]).strip().splitlines()[-1])
    assert len(report["figures"]) == len(code)
    return report["backend"], list(zip(code, report["figures"]))


def _hidden(cells):
    return [(k, cell.source.splitlines()[0]) for k, (cell, drawn) in enumerate(cells) if drawn and not _images(cell)]


def test_the_check_sees_a_figure_hidden_by_a_backend_switch(tmp_path, monkeypatch):
    # the failure of issue 16: a library call switches to Agg, and the figures after it never show
    monkeypatch.setenv("MPLBACKEND", INLINE)
    notebook = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("import matplotlib.pyplot as plt\nplt.plot([0, 1])"),
        nbformat.v4.new_code_cell("import matplotlib\nmatplotlib.use('Agg')\nplt.plot([1, 0])"),
    ])
    backend, cells = _run_counting_figures(notebook, tmp_path)
    assert [drawn for _, drawn in cells] == [1, 1]
    assert _hidden(cells) == [(1, "import matplotlib")]
    assert "matplotlib_inline" not in backend


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_shows_every_figure(path, tmp_path, monkeypatch):
    monkeypatch.setenv("DOWNHOLE_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", INLINE)        # what a Jupyter kernel uses; conftest set Agg for pytest
    monkeypatch.setenv("DOWNHOLE_OUT", str(tmp_path))
    backend, cells = _run_counting_figures(nbformat.read(path, as_version=4), path.parent)
    assert "matplotlib_inline" in backend, "a cell switched the backend: later figures are not shown"
    hidden = _hidden(cells)
    assert not hidden, f"cells that draw a figure but show none: {hidden}"
    assert sum(drawn for _, drawn in cells) > 0
