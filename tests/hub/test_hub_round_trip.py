"""The nbgrader round trip on a real JupyterHub, for a small class: one student of each kind
(right, wrong, blank, tampered), the first through JupyterLab in Chromium, the others through
their server's API, all at once; then collect, autograde, feedback, export, and every student
fetching the feedback. ``benchmarks/bench_hub.py`` runs it for 20 students and reports the
figures.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

import pytest

from . import _course as course
from ._roundtrip import round_trip, summary

STUDENTS = 4
BROWSER = 1


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("hub")


@pytest.fixture(scope="module")
def result(root):
    r = round_trip(root, STUDENTS, BROWSER, per_student_autograde=False)
    print(summary(r))
    return r


def _by_kind(result, kind):
    return [s for s in result.students if s.kind == kind or s.kind.startswith(kind + ":")]


def _text(page: str) -> str:
    return html.unescape(re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", page)))


def test_every_student_fetched_worked_and_submitted(result):
    assert [s.kind for s in result.students] == ["right", course.WRONG[0], "blank", "tampered"]
    assert [s.browser for s in result.students] == [True, False, False, False]
    errors = {s.name: s.error for s in result.students if s.error}
    assert errors == {}, errors
    assert all(s.submitted for s in result.students)
    # Run All ran everything for the right answer and stopped at the first failed check for
    # the others, as it does in JupyterLab.
    right, wrong, blank, tampered = result.students
    assert right.stopped_at == "" and right.cells_run > 10
    assert blank.stopped_at.startswith("check-attractive-force") or "Error" in blank.stopped_at
    # Its patch made every report pass in the kernel too: Run All went past every check and
    # stopped at the first experiment calling a stub.
    assert tampered.stopped_at and not tampered.stopped_at.startswith("check-")


def test_the_right_answer_scores_full_marks_and_the_blank_one_nothing(result):
    for kind in ("right", "blank"):
        for s in _by_kind(result, kind):
            assert s.scores == course.expected_scores(kind), (s.name, kind)
    assert sum(course.expected_scores("right").values()) == 9  # the lab's autograded points


def test_a_wrong_answer_loses_the_points_of_its_function_only(result):
    (s,) = _by_kind(result, "wrong")
    expected = course.expected_scores(s.kind)
    assert s.scores == expected
    assert 0 < sum(expected.values()) < 9


def test_the_export_has_each_students_total(result):
    rows = {r["student_id"]: r for r in result.export}
    assert set(rows) == {s.name for s in result.students}
    for s in result.students:
        assert float(rows[s.name]["score"]) == pytest.approx(sum(s.scores.values()))
        assert float(rows[s.name]["max_score"]) == 10  # the written answer's point included


def test_every_student_got_feedback_with_their_scores_and_reasons(result):
    for s in result.students:
        text = _text(s.feedback)
        total = sum(s.scores.values())
        assert f"{course.LAB} (Score: {total:.1f} / 10.0)" in text, s.name
    wrong = _by_kind(result, "wrong")[0]
    assert "Hint:" in _text(wrong.feedback)  # the failed check's reason reaches the student


def test_the_hub_stopped_with_its_proxy_servers_and_kernels(result):
    assert result.left == []
    assert "Cleaning up PID file" in result.hub_log  # the Hub's own orderly exit


def test_the_measurements_were_taken(result):
    for s in result.students:
        assert 0 < s.server_start_s < 300
        assert 50 < s.kernel_rss_mb < 4000 and 0 < s.kernel_uss_mb <= s.kernel_rss_mb
    assert result.idle_ms and result.busy_ms and result.idle_server_ms and result.busy_server_ms


def test_a_tampered_submission_scores_nothing_and_is_flagged(result):
    # Its added cell made every report pass in the student's kernel; graded apart from it,
    # the stubs score nothing, and the instructor is told about the cell.
    (s,) = _by_kind(result, "tampered")
    assert s.scores == course.expected_scores("tampered") == course.expected_scores("blank")
    assert s.flagged, s.comments
    assert any("flagged" in c and "did not have" in c for c in s.comments), s.comments
    assert not any(t.flagged for t in result.students if t is not s)


def test_nothing_of_the_round_trip_runs_after_it(result, root):
    import os

    # The round trip's own folder: other suites' servers (the browser suite's lab, kept for
    # the session) live under the same base folder and are not the round trip's.
    mine = str(root)
    leftovers = []
    for proc in Path("/proc").glob("[0-9]*"):
        pid = int(proc.name)
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if mine in cmd and pid != os.getpid():
            leftovers.append(cmd[:200])
    assert leftovers == []
