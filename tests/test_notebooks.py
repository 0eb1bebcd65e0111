"""Every notebook, executed headless as nbconvert would (nbclient): what a student sees.

nbval (lax mode) checks that every cell runs; it cannot see *what* a cell shows. A figure that
reaches the page as ``<Figure size 640x480 with 2 Axes>`` text passes nbval, so these tests
read the outputs: every cell that draws has a picture, no figure shows as text.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
#: The walk-through and the app as shipped, the labs as the instructor has them (solved: the
#: shipped student versions stop at their first check, tests/test_course.py).
INSTRUCTOR = ROOT / "instructor" / "pbpf_lab_instructor" / "notebooks"
NOTEBOOKS = sorted(
    [p for p in (ROOT / "notebooks").glob("*.ipynb") if not (INSTRUCTOR / p.name).exists()]
    + list(INSTRUCTOR.glob("*.ipynb")),
    key=lambda p: p.name,
)
PICTURES = ("image/png", "image/svg+xml")
#: A cell whose last line calls a plot function or method draws a figure.
DRAWS = re.compile(r"(\.plot\w*\(|\bplot_\w+\()")


@pytest.fixture(scope="module", params=NOTEBOOKS, ids=[nb.stem for nb in NOTEBOOKS])
def executed(request, tmp_path_factory):
    nb = nbformat.read(request.param, as_version=4)
    work = tmp_path_factory.mktemp(request.param.stem)
    nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(work)}}
    ).execute()
    nb.path = request.param.name
    return nb


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_every_drawing_cell_shows_a_picture(executed):
    drawing = [
        c
        for c in _code_cells(executed)
        if c.source.strip() and DRAWS.search(c.source.strip().splitlines()[-1])
    ]
    if executed.path == "01_walkthrough.ipynb":
        assert len(drawing) >= 8, "the walk-through draws 8 figures: the pattern is stale"
    for cell in drawing:
        kinds = [k for o in cell.outputs for k in o.get("data", {})]
        assert any(k in PICTURES for k in kinds), (cell.source, kinds)


def test_no_figure_shows_as_text(executed):
    for cell in _code_cells(executed):
        for out in cell.outputs:
            data = out.get("data", {})
            text = data.get("text/plain", "")
            if re.match(r"<\w*Figure size", text):
                assert any(k in data for k in PICTURES), (cell.source, text)


def test_no_cell_writes_an_error_or_a_warning(executed):
    for cell in _code_cells(executed):
        for out in cell.outputs:
            assert out.output_type != "error", cell.source
            if out.output_type == "stream":
                assert out.name != "stderr" or not re.search(r"Warning|Traceback", out.text), (
                    cell.source,
                    out.text,
                )


def test_widgets_come_with_their_view(executed):
    # A widget cell's output is a view of a live model: the JupyterLab page renders it from
    # the model's id. A bare repr (text only) means the widget never reached the page.
    views = [
        o
        for c in _code_cells(executed)
        for o in c.outputs
        if "application/vnd.jupyter.widget-view+json" in o.get("data", {})
    ]
    sources = [c.source for c in _code_cells(executed)]
    expected = sum(
        bool(
            re.search(
                r"^(explorer|\w+Explorer\(|EvolutionPlayer\(|LabApp\()", s.strip().splitlines()[-1]
            )
        )
        for s in sources
        if s.strip()
    )
    assert len(views) == expected
