import base64
import json
import re

import pytest
from matplotlib.figure import Figure

from pbpf_lab.errors import OutputExistsError
from pbpf_lab.report import Section, figure_png, read_report, render_html, write_report


def small_png():
    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1], [1, 0])
    return figure_png(fig, dpi=20)


def test_html_embeds_each_figure_and_escapes_text():
    png = small_png()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    page = render_html(
        "T <1>", "sub", [("LE", "0.1 px")], [Section("A & B", "x < y", png, "a.png", [("k", "v")])]
    )
    assert "T &lt;1&gt;" in page and "A &amp; B" in page and "x &lt; y" in page
    uris = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page)
    assert [base64.b64decode(u) for u in uris] == [png]


def test_write_report_is_whole_and_refuses_to_overwrite(tmp_path):
    out = tmp_path / "r"
    png = small_png()
    write_report(
        out,
        {"a": 1},
        "t",
        "s",
        [],
        [Section("fig", png=png, filename="f.png")],
        extra_files={"commands.csv": "step,op\n"},
    )
    assert sorted(p.name for p in out.iterdir()) == [
        "commands.csv",
        "f.png",
        "report.html",
        "report.json",
    ]
    assert read_report(out) == {"a": 1} and (out / "f.png").read_bytes() == png
    with pytest.raises(OutputExistsError):
        write_report(out, {"a": 2}, "t", "s", [], [])
    with pytest.raises(TypeError):  # unserialisable report: nothing replaced
        write_report(out, {"a": object()}, "t", "s", [], [], force=True)
    assert json.loads((out / "report.json").read_text()) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]
