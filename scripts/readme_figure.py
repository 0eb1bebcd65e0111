"""Draw the README's overview figure, images/overview.png: detection, plan, execution on map0.

    PYTHONPATH=. python scripts/readme_figure.py

Deterministic: the bundled map0, its Table 2 mission, 30 runs from seed 0, and 2 % wheel
noise seeded 0, as ``pbpf-lab demo`` does.
"""

from __future__ import annotations

import sys
from pathlib import Path

from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pbpf_lab.figures import figure_png  # noqa: E402
from pbpf_lab.figures.planning import plot_plan  # noqa: E402
from pbpf_lab.figures.tracking import plot_trajectory  # noqa: E402
from pbpf_lab.figures.vision import plot_detection  # noqa: E402
from pbpf_lab.maps import paper_map  # noqa: E402
from pbpf_lab.output import write_bytes  # noqa: E402
from pbpf_lab.pipeline import PipelineSettings, run_pipeline  # noqa: E402
from pbpf_lab.robot import RobotSettings  # noqa: E402


def main() -> int:
    m = paper_map("map0")
    r = run_pipeline(
        m.image_path,
        m.start_m,
        m.goal_m,
        truth_px=m.truth_px,
        workers=1,
        settings=PipelineSettings(robot=RobotSettings(wheel_noise=0.02)),
    )
    fig = Figure(figsize=(16, 4.4), layout="constrained")
    a, b, c = fig.subplots(1, 3)
    plot_detection(
        r.detection,
        ax=a,
        truth_px=m.truth_px,
        title=f"1. GMF detection: {r.detection.n_obstacles} obstacles, "
        f"LE {r.score.le_px:.2f} px (paper 2.27)",
    )
    plot_plan(r.plan, ax=b)
    b.set_title(
        f"2. PBPF path {r.plan.length_m:.3f} m (paper best {m.paper.best_m} m, "
        f"optimum {r.experiment.optimal.length_m:.3f} m)"
    )
    plot_trajectory(r.trajectory, ax=c, workspace=r.detection.workspace())
    c.set_title(f"3. {len(r.commands)} commands, executed with 2 % wheel noise")
    write_bytes(ROOT / "images" / "overview.png", figure_png(fig, dpi=80))
    print(r.reason)
    return 0


if __name__ == "__main__":
    sys.exit(main())
