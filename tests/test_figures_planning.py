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
    return [ln for ln in ax.lines if len(ln.get_xdata()) == len(path)
            and np.allclose(np.column_stack([ln.get_xdata(), ln.get_ydata()]), path)]


def test_plan_figure_draws_the_path_the_optimum_and_the_field():
    m = paper_map("map2")
    p = plan(m.workspace(), m.start_m, m.goal_m, FAST, rng=0, record=False)
    fig = p.plot()
    ax = fig.axes[0]
    assert len(lines_with(ax, p.path_m)) == 1
    assert len(lines_with(ax, p.optimal.path_m)) == 1
    assert "reached" in ax.get_title() and "x optimal" in ax.get_title()
    img = ax.images[0].get_array()
    assert img.shape == (150, 200) and np.all(np.isfinite(img))
    assert ax.get_ylim()[0] > ax.get_ylim()[1]  # y down, as in the image


def test_a_trapped_path_is_marked():
    m = paper_map("map0")
    p = plan(m.workspace(), m.start_m, m.goal_m, FAST.with_(genes="paper"), rng=0,
             record=False)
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
    core = sorted(f"pbpf_lab.{p.stem}" for p in Path(pbpf_lab.__file__).parent.glob("*.py")
                  if p.stem not in ("report", "__main__"))
    assert "pbpf_lab.detection" in core and "pbpf_lab.rollout" in core
    code = (f"import sys, {', '.join(core)}, pbpf_lab.cli.plan, pbpf_lab.cli.reproduce; "
            "print(sorted(m for m in ('matplotlib', 'ipywidgets') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
