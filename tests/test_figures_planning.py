import numpy as np
import pytest
from matplotlib.collections import LineCollection

from pbpf_lab.experiment import run_experiment
from pbpf_lab.field import FieldParams
from pbpf_lab.figures import planning
from pbpf_lab.maps import paper_map
from pbpf_lab.pbga import PBGASettings
from pbpf_lab.pbpf import PBPFSettings, plan

FAST = PBPFSettings(ga=PBGASettings(population=6, generations=3))


def lines_with(ax, path):
    return [
        ln
        for ln in ax.lines
        if len(ln.get_xdata()) == len(path)
        and np.allclose(np.column_stack([ln.get_xdata(), ln.get_ydata()]), path)
    ]


def test_plan_figure_draws_the_path_the_optimum_and_the_field():
    m = paper_map("map2")
    p = plan(m.workspace(), m.start_m, m.goal_m, FAST, rng=0, record=False)
    fig = p.plot()
    ax = fig.axes[0]
    assert len(lines_with(ax, p.path_m)) == 1
    assert len(lines_with(ax, p.optimal.path_m)) == 1
    assert "reached" in ax.get_title() and "x optimal" in ax.get_title()
    img = ax.images[0].get_array()  # coloured once, uint8 RGBA
    assert img.shape == (150, 200, 4) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 4), axis=0)) > 100  # a field, not a flat colour
    assert ax.get_ylim()[0] > ax.get_ylim()[1]  # y down, as in the image


def test_a_trapped_path_is_marked():
    m = paper_map("map0")
    p = plan(m.workspace(), m.start_m, m.goal_m, FAST.with_(genes="paper"), rng=0, record=False)
    fig = planning.plot_path(p.path, workspace=p.workspace)
    ax = fig.axes[0]
    assert any(t.get_text() == "stuck" for t in ax.texts)
    with pytest.raises(ValueError, match="record=True"):
        p.plot_history()


def test_history_figure_has_one_best_path_per_generation():
    m = paper_map("map3")
    p = plan(m.workspace(), m.start_m, m.goal_m, FAST, rng=1)
    fig = p.plot_history()
    lc = [c for c in fig.axes[2].collections if isinstance(c, LineCollection)]
    assert len(lc) == 1 and len(lc[0].get_segments()) == len(p.history) == 4


def test_field_components_and_experiment_figure():
    m = paper_map("map5")
    ws = m.workspace()
    for comp in ("potential", "attractive", "repulsive"):
        fig = planning.plot_field(ws, m.goal_m, FieldParams(1.0, 1e-4, 0.1), component=comp)
        assert np.all(np.isfinite(fig.axes[0].images[0].get_array()))
    with pytest.raises(ValueError):
        planning.plot_field(ws, m.goal_m, component="magnetic")
    ex = run_experiment(ws, m.start_m, m.goal_m, FAST, runs=2, workers=1)
    ax = ex.plot().axes[0]
    for r in ex.runs:
        assert lines_with(ax, r.path_m)


def test_the_core_modules_never_import_a_face():
    # Every top-level module but the report (a face) is core: it must import, and run
    # headless, without matplotlib or ipywidgets.
    import subprocess
    import sys
    from pathlib import Path

    import pbpf_lab

    core = sorted(
        f"pbpf_lab.{p.stem}"
        for p in Path(pbpf_lab.__file__).parent.glob("*.py")
        if p.stem not in ("report", "__main__")
    )
    assert "pbpf_lab.detection" in core and "pbpf_lab.rollout" in core
    code = (
        f"import sys, {', '.join(core)}, pbpf_lab.cli.plan, pbpf_lab.cli.reproduce; "
        "print(sorted(m for m in ('matplotlib', 'ipywidgets') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_the_field_view_colours_the_component_through_its_colormap():
    m = paper_map("map0")
    fig = planning.new_figure()
    view = planning.FieldView(fig.add_subplot(), m.workspace(), m.goal_m)
    from pbpf_lab.field import field_grid

    grid = field_grid(m.workspace(), m.goal_m, FieldParams(kr=3e-4), 0.03, view.shape)
    view.show_field(grid, "repulsive")
    values = np.minimum(grid.repulsive, grid.attractive.max())
    np.testing.assert_array_equal(view.values, values)
    assert view.image.get_clim() == (values.min(), values.max())  # a colour bar's scale
    lo, hi = values.min(), values.max()
    import matplotlib

    expected = matplotlib.colormaps["viridis"]((values - lo) / (hi - lo), bytes=True)
    np.testing.assert_array_equal(view.image.get_array(), expected)


def test_contour_lines_lie_on_their_levels_and_match_matplotlibs_choice():
    rng = np.random.default_rng(3)
    x, y = np.linspace(0, 2, 60), np.linspace(0, 1, 40)
    X, Y = np.meshgrid(x, y)
    for _ in range(5):
        a, b, c = rng.uniform(-2, 2, 3)
        z = a * X + b * Y + c * X * Y  # bilinear: exact on every cell
        lines = planning.contour_lines(x, y, z, 8)
        cs = planning.new_figure().add_subplot().contour(x, y, z, levels=8)
        inside = {round(float(v), 6) for v in cs.levels if z.min() < v < z.max()}
        assert {
            round(float(a * p[0] + b * p[1] + c * p[0] * p[1]), 6) for line in lines for p in line
        } == inside  # every level, on its level
    assert planning.contour_lines(x, y, np.ones_like(X), 8) == []  # a flat field: none


def test_arrows_point_along_their_directions_and_skip_zero_ones():
    rng = np.random.default_rng(4)
    at = rng.uniform(0, 1, (30, 2))
    d = rng.normal(size=(30, 2))
    d[5] = 0.0
    d[9] = np.nan
    p = planning.arrows_path(at, d, 0.05, 0.002)
    v = p.vertices.reshape(-1, 8, 2)
    keep = np.setdiff1d(np.arange(30), [5, 9])
    assert len(v) == len(keep)
    u = d[keep] / np.linalg.norm(d[keep], axis=1, keepdims=True)
    np.testing.assert_allclose(v[:, 3], at[keep] + 0.05 * u)  # the tips
    np.testing.assert_allclose((v[:, 0] + v[:, 6]) / 2, at[keep])  # tails on the points
    np.testing.assert_allclose(np.linalg.norm(v[:, 0] - v[:, 6], axis=1), 0.002)
