"""The report of a run: ``report.json``, one PNG per figure and one ``report.html``.

A face over the core (it draws with matplotlib). The HTML embeds its figures as data URIs so
the one file reads offline, mailed or moved on its own; the PNGs beside it are the same
figures for slides. The folder is staged and moved into place whole
(:func:`pbpf_lab.output.staged_directory`): an error or Ctrl-C leaves no half report.
"""

from __future__ import annotations

import base64
import html
import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from .output import staged_directory, write_bytes, write_json, write_text


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render a matplotlib Figure to PNG bytes (Agg, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


@dataclass(frozen=True)
class Section:
    """One part of the report: a heading, a paragraph, an optional figure and key numbers.

    ``filename`` is where the figure's PNG goes in the report folder.
    """

    title: str
    text: str = ""
    png: bytes | None = field(default=None, repr=False)
    filename: str | None = None
    rows: Sequence[tuple[str, str]] = ()


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 980px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
h1 { margin-bottom: 0.2em; } .sub { color: #666; margin-top: 0; }
section { border-top: 1px solid #ddd; padding-top: 0.8em; margin-top: 1.4em; }
table { border-collapse: collapse; margin: 0.6em 0; }
td, th { padding: 0.2em 0.8em; border-bottom: 1px solid #eee; text-align: left; }
td.v { font-variant-numeric: tabular-nums; }
img { max-width: 100%; border: 1px solid #eee; }
.bad { color: #b00; font-weight: bold; } .good { color: #070; font-weight: bold; }
"""


def _rows_html(rows: Sequence[tuple[str, str]]) -> str:
    if not rows:
        return ""
    body = "".join(f"<tr><th>{html.escape(k)}</th><td class='v'>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    return f"<table>{body}</table>"


def render_html(title: str, subtitle: str, summary: Sequence[tuple[str, str]],
                sections: Sequence[Section]) -> str:
    """A self-contained HTML page: summary table, then each section with its figure inline."""
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1><p class='sub'>{html.escape(subtitle)}</p>",
             _rows_html(summary)]
    for s in sections:
        parts.append(f"<section><h2>{html.escape(s.title)}</h2>")
        if s.text:
            parts.append(f"<p>{html.escape(s.text)}</p>")
        parts.append(_rows_html(s.rows))
        if s.png is not None:
            uri = base64.b64encode(s.png).decode("ascii")
            parts.append(f"<img alt='{html.escape(s.title)}' src='data:image/png;base64,{uri}'>")
        parts.append("</section>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_report(out_dir: str | Path, report: dict, title: str, subtitle: str,
                 summary: Sequence[tuple[str, str]], sections: Sequence[Section],
                 extra_files: dict[str, str] | None = None, force: bool = False) -> Path:
    """Write ``report.json``, the figures, ``report.html`` and ``extra_files`` to ``out_dir``.

    Everything is written to a temporary folder first and moved into place at the end.

    Raises
    ------
    OutputExistsError
        If ``out_dir`` exists and ``force`` is false.
    """
    out_dir = Path(out_dir)
    with staged_directory(out_dir, force=force) as tmp:
        write_json(tmp / "report.json", report)
        for s in sections:
            if s.png is not None and s.filename:
                write_bytes(tmp / s.filename, s.png)
        for name, text in (extra_files or {}).items():
            write_text(tmp / name, text)
        write_text(tmp / "report.html", render_html(title, subtitle, summary, sections))
    return out_dir


def read_report(out_dir: str | Path) -> dict:
    """Read a report folder's ``report.json`` back."""
    return json.loads((Path(out_dir) / "report.json").read_text())
