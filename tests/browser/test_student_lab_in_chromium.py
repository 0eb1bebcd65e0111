"""A lab as a student gets it (the shipped student version), in JupyterLab, in Chromium.

Run All on a fresh lab stops at the first check, whose function is not written yet: the
student reads there, in the check's output, why it stopped and what to do, and the
notebook's first cell says so before they start.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ._lab_driver import (
    Console,
    Lab,
    code_cells,
    open_notebook,
    run_all,
    screenshot_notebook,
    wait_until,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def student_lab(tmp_path_factory):
    lab = Lab(tmp_path_factory.mktemp("student-lab"), notebooks=ROOT / "notebooks").start()
    yield lab
    lab.stop()


def test_run_all_on_a_fresh_lab_stops_at_the_first_check_and_says_why(student_lab, browser, shots):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    console = Console(page)
    open_notebook(page, student_lab, "03_lab_field.ipynb")
    intro = wait_until(  # a markdown cell is rendered after the notebook opens
        page,
        """() => document.querySelector('.jp-MarkdownCell .jp-RenderedMarkdown')?.innerText""",
        None,
        60_000,
        "the first markdown cell to render",
    )
    assert "Run All runs the notebook down to the first check that fails" in " ".join(intro.split())
    with pytest.raises(AssertionError, match="not written yet"):
        run_all(page, timeout_ms=120_000)
    cells = code_cells(page)
    k = next(i for i, c in enumerate(cells) if "check_attractive_force" in c["source"])
    check = " ".join(cells[k]["text"].split())
    assert "attractive_force: 0 of 3 cases pass" in check
    assert "Run All stops at the first check that fails" in check
    assert "write the function above, run its cell" in check
    screenshot_notebook(page, shots / "03_lab_field-student-run-all.png")
    prompts = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-CodeCell .jp-InputPrompt")
    after = [prompts.nth(i).text_content() for i in range(k + 1, len(cells))]
    assert after and all("[ ]" in p or p.strip() in ("[ ]:", "") for p in after), after
    assert console.errors == []
    page.close()
    student_lab.shutdown_kernels()
