"""Draw the planning stage's lesson for docs/planning.md: the paper's field trapped on map0
and map5, and the via-point gene set steering round the same traps.

    PYTHONPATH=. python scripts/planning_figures.py [OUT.png]
"""

import io
import sys

from matplotlib.figure import Figure

from pbpf_lab.maps import paper_map
from pbpf_lab.output import write_bytes
from pbpf_lab.pbpf import PBPFSettings, plan


def main(out="docs/planning_traps.png"):
    fig = Figure(figsize=(13, 10), layout="constrained")
    axes = fig.subplots(2, 2)
    for row, name in zip(axes, ("map0", "map5"), strict=True):
        m = paper_map(name)
        ws = m.workspace()
        for ax, genes in zip(row, ("paper", "via"), strict=True):
            p = plan(ws, m.start_m, m.goal_m, PBPFSettings(genes=genes), rng=0, record=False)
            p.plot(ax=ax)
            ax.set_title(
                f"{name}, genes '{genes}': {p.outcome.value}, {p.length_m:.3f} m "
                f"(optimal {p.optimal.length_m:.3f} m)",
                fontsize=10,
            )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=72)
    # A palette of 128 colours keeps the committed image small (the field is smooth).
    from PIL import Image

    small = io.BytesIO()
    Image.open(io.BytesIO(buf.getvalue())).convert("RGB").quantize(
        128, method=Image.Quantize.FASTOCTREE
    ).save(small, format="png", optimize=True)
    write_bytes(out, small.getvalue())
    return out


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
