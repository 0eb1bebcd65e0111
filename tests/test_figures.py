"""Figures show themselves in a notebook without pyplot, and still save to a file."""

import pytest

from pbpf_lab.figures import LabFigure, new_axes
from pbpf_lab.maps import paper_map

IPython = pytest.importorskip("IPython")


def _formats(obj):
    from IPython.core.formatters import DisplayFormatter

    data, _ = DisplayFormatter().format(obj)
    return data


def test_a_bare_figure_formats_as_png_where_pyplot_was_never_imported():
    fig, ax = new_axes()
    ax.plot([0, 1], [1, 0])
    data = _formats(fig)
    assert data["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
    assert data["text/plain"].startswith("<LabFigure size 640x480")


@pytest.mark.parametrize("draw", ["scene", "template", "detection"])
def test_result_plots_are_lab_figures(draw, tmp_path):
    m = paper_map("map4")
    if draw == "scene":
        fig = m.scene().plot()
    elif draw == "template":
        from pbpf_lab.template import bundled_template

        fig = bundled_template().plot()
    else:
        from pbpf_lab.detection import detect

        fig = detect(m.image_path).plot(truth_px=m.truth_px)
    assert isinstance(fig, LabFigure)
    assert "image/png" in _formats(fig)
    fig.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_a_given_axes_draws_on_its_own_figure():
    from matplotlib.figure import Figure

    outer = Figure()
    ax = outer.add_subplot()
    fig, got = new_axes(ax)
    assert fig is outer and got is ax
