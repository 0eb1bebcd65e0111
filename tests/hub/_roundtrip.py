"""The nbgrader round trip on a real JupyterHub, measured: what ``tests/hub`` asserts and
``benchmarks/bench_hub.py`` reports.

The instructor releases the lab; every student fetches it, works it
(:func:`tests.hub._course.kinds`), runs it all in a kernel of their own server and submits,
all at once; the instructor collects, autogrades, writes and releases the feedback and
exports the grades; every student fetches the feedback. The instructor's commands run in a
kernel of the instructor's server (as in a terminal there); the students work through their
server's REST API and kernel websocket (:mod:`tests.hub._kernel`), and the ``browser``
students through the assignment list in JupyterLab in Chromium (:mod:`tests.hub._browser`).

Measured: each server's start (from the spawn request to ready, all asked at once), each
student kernel's memory after Run All (RSS, and USS: what it alone holds), the Hub's and a
server's response time to a request before and while the students run, and the autograde time
of each submission.
"""

from __future__ import annotations

import csv
import json
import statistics
import threading
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from . import _course as course
from ._hub import Hub, cmdline, descendants
from ._kernel import RemoteKernel

NOTEBOOK = f"{course.ASSIGNMENT}/{course.LAB}.ipynb"


@dataclass
class Student:
    name: str
    kind: str
    browser: bool = False
    server_start_s: float = 0.0
    run_all_s: float = 0.0
    cells_run: int = 0
    stopped_at: str = ""
    kernel_rss_mb: float = 0.0
    kernel_uss_mb: float = 0.0
    submitted: bool = False
    autograde_s: float = 0.0
    scores: dict = field(default_factory=dict)
    flagged: bool = False
    comments: list = field(default_factory=list)
    feedback: str = ""
    error: str = ""


@dataclass
class Result:
    students: list[Student]
    instructor_log: list[str] = field(default_factory=list)
    idle_ms: list[float] = field(default_factory=list)
    busy_ms: list[float] = field(default_factory=list)
    idle_server_ms: list[float] = field(default_factory=list)
    busy_server_ms: list[float] = field(default_factory=list)
    phases_s: dict = field(default_factory=dict)
    export: list[dict] = field(default_factory=list)
    left: list[str] = field(default_factory=list)
    hub_log: str = ""


def memory_mb(pid: int) -> tuple[float, float]:
    """RSS and USS (private pages) of ``pid``, MB."""
    rss = uss = 0.0
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            key, _, value = line.partition(":")
            if key == "Rss":
                rss = int(value.split()[0]) / 1024
            elif key in ("Private_Clean", "Private_Dirty"):
                uss += int(value.split()[0]) / 1024
    except OSError:
        pass
    return rss, uss


def kernel_pid(hub: Hub, kernel_id: str) -> int | None:
    for pid in descendants(hub.proc.pid):
        if f"kernel-{kernel_id}.json" in cmdline(pid):
            return pid
    return None


class Probe(threading.Thread):
    """Times a Hub API request and a request to a user's server, every ``period_s``, into
    ``idle`` or ``busy`` lists as the ``busy`` event says."""

    def __init__(self, hub: Hub, user: str, result: Result, period_s: float = 0.25):
        super().__init__(daemon=True)
        self.hub, self.user, self.result, self.period_s = hub, user, result, period_s
        self.busy, self.done = threading.Event(), threading.Event()

    def run(self) -> None:
        while not self.done.is_set():
            busy = self.busy.is_set()
            for target, path in (
                ("hub", f"/hub/api/users/{self.user}"),
                ("server", f"/user/{self.user}/api/status"),
            ):
                t0 = time.perf_counter()
                try:
                    self.hub.request("GET", path, timeout_s=30)
                except Exception:  # a probe that fails counts as the whole timeout
                    pass
                ms = 1e3 * (time.perf_counter() - t0)
                lists = {
                    ("hub", False): self.result.idle_ms,
                    ("hub", True): self.result.busy_ms,
                    ("server", False): self.result.idle_server_ms,
                    ("server", True): self.result.busy_server_ms,
                }
                lists[(target, busy)].append(ms)
            self.done.wait(self.period_s)


def instructor_run(hub: Hub, kernel: RemoteKernel, *args: str, timeout_s: float = 1800) -> dict:
    """``nbgrader ARGS`` in the course folder, in the instructor's kernel: its exit code,
    seconds and output's tail."""
    code = (
        "import json, subprocess, sys, time, os\n"
        "t0 = time.perf_counter()\n"
        f"r = subprocess.run([os.path.join(os.path.dirname(sys.executable), 'nbgrader'), "
        f"*{list(args)!r}], cwd={str(course.Course(hub.root).course_dir)!r}, "
        "capture_output=True, text=True)\n"
        "print(json.dumps({'rc': r.returncode, 's': time.perf_counter() - t0, "
        "'out': (r.stdout + r.stderr)[-4000:]}))\n"
    )
    (run,) = kernel.run_all([code], timeout_s=timeout_s)
    text = "".join(o.get("text", "") for o in run.outputs if o["output_type"] == "stream")
    if run.status != "ok" or not text.strip():
        raise RuntimeError(f"nbgrader {' '.join(args)} did not run: {run.outputs}")
    out = json.loads(text.strip().splitlines()[-1])
    if out["rc"] != 0:
        raise RuntimeError(f"nbgrader {' '.join(args)} failed: {out['out']}")
    return out


def _work(hub: Hub, s: Student, kernels: dict, lock: threading.Lock) -> None:
    """One student through the REST API: fetch, answer, Run All, save, submit."""
    q = f"?course_id={course.COURSE_ID}&assignment_id={course.ASSIGNMENT}"
    hub.user_api(s.name, "POST", "/assignments/fetch" + q, b"")
    model = hub.user_api(s.name, "GET", f"/api/contents/{NOTEBOOK}?content=1")
    nb = course.answer(model["content"], s.kind)
    hub.user_api(
        s.name,
        "PUT",
        f"/api/contents/{NOTEBOOK}",
        {"type": "notebook", "format": "json", "content": nb},
    )
    kernel = RemoteKernel(hub, s.name, NOTEBOOK)
    with lock:
        kernels[s.name] = kernel
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    t0 = time.perf_counter()
    runs = kernel.run_all([course.src(c) for c in code])
    s.run_all_s = time.perf_counter() - t0
    s.cells_run = sum(r.status in ("ok", "error") for r in runs)
    failed = [
        course.meta(c).get("grade_id", f"cell {i}")
        for i, (c, r) in enumerate(zip(code, runs, strict=True))
        if r.status == "error"
    ]
    s.stopped_at = failed[0] if failed else ""
    pid = kernel_pid(hub, kernel.kernel_id)
    if pid:
        s.kernel_rss_mb, s.kernel_uss_mb = memory_mb(pid)
    for i, (cell, run) in enumerate(zip(code, runs, strict=True)):
        cell["outputs"] = run.outputs
        cell["execution_count"] = i + 1 if run.status != "aborted" else None
    hub.user_api(
        s.name,
        "PUT",
        f"/api/contents/{NOTEBOOK}",
        {"type": "notebook", "format": "json", "content": nb},
    )
    hub.user_api(s.name, "POST", "/assignments/submit" + q, b"")
    s.submitted = True


def _feedback(hub: Hub, s: Student) -> None:
    q = f"?course_id={course.COURSE_ID}&assignment_id={course.ASSIGNMENT}"
    hub.user_api(s.name, "POST", "/assignments/fetch_feedback" + q, b"")
    found = sorted(hub.home(s.name).glob(f"{course.ASSIGNMENT}/feedback/*/{course.LAB}.html"))
    s.feedback = found[-1].read_text(errors="replace") if found else ""


def _scores(course_dir: Path, students: list[Student]) -> None:
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{course_dir / 'gradebook.db'}", course.COURSE_ID) as gb:
        nb = course.instructor_notebook()
        solutions = [
            course.meta(c)["grade_id"] for c in nb["cells"] if course.meta(c).get("solution")
        ]
        for s in students:
            for gid in course.autograded_cells(nb):
                try:
                    g = gb.find_grade(gid, course.LAB, course.ASSIGNMENT, s.name)
                except Exception:  # not graded: no grade row
                    continue
                s.scores[gid] = g.auto_score
            try:
                s.flagged = bool(
                    gb.find_submission_notebook(course.LAB, course.ASSIGNMENT, s.name).flagged
                )
            except Exception:
                continue
            for gid in solutions:  # what the autograder said on the solution cells
                try:
                    c = gb.find_comment(gid, course.LAB, course.ASSIGNMENT, s.name)
                except Exception:
                    continue
                if c.auto_comment:
                    s.comments.append(f"{gid}: {c.auto_comment}")


class RoundTrip:
    """The round trip's phases, in order (:func:`round_trip` runs them)."""

    def __init__(
        self,
        root: Path,
        n_students: int,
        browser_students: int,
        test_mode: bool,
        per_student_autograde: bool = True,
    ):
        self.per_student_autograde = per_student_autograde
        self.course = course.Course(root).write()
        self.names = [f"s{i + 1:02d}" for i in range(n_students)]
        self.students = [
            Student(n, k) for n, k in zip(self.names, course.kinds(n_students), strict=True)
        ]
        # The browser students: the first ones (a right answer, then a wrong one, ...).
        for s in self.students[:browser_students]:
            s.browser = True
        self.result = Result(self.students)
        self.hub = Hub(
            root,
            environment={"PBPF_LAB_TEST_MODE": "1" if test_mode else "0"},
            extra_config=self.course.hub_config(),
            admin_users={course.INSTRUCTOR},
        )
        self.kernels: dict[str, RemoteKernel] = {}
        self.lock = threading.Lock()
        self.browser = None
        self.teacher: RemoteKernel | None = None

    def log(self, step, out) -> None:
        self.result.instructor_log.append(f"nbgrader {' '.join(step)}: {out['s']:.1f} s")

    def servers(self) -> None:
        """Every server asked for at once; each one's start measured from then."""
        hub, users = self.hub, [course.INSTRUCTOR, *self.names]
        if any(s.browser for s in self.students):
            from ._browser import BrowserStudents, write_lab_settings

            for s in self.students:
                if s.browser:
                    write_lab_settings(hub.home(s.name))
            self.browser = BrowserStudents()
        hub.start()
        hub.add_users(self.names)  # (the instructor is made as an admin)
        t0 = time.monotonic()
        for u in users:
            hub.spawn(u)
        with ThreadPoolExecutor(8) as pool:
            ready = dict(zip(users, pool.map(hub.wait_ready, users), strict=True))
        for s in self.students:
            s.server_start_s = ready[s.name] - t0
        self.result.phases_s["servers"] = max(ready.values()) - t0

    def release(self) -> None:
        t = time.monotonic()
        self.teacher = RemoteKernel(self.hub, course.INSTRUCTOR, "pbpf-course/instructor.ipynb")
        for step in (
            ("generate_assignment", course.ASSIGNMENT, "--force"),
            ("release_assignment", course.ASSIGNMENT, "--force"),
        ):
            self.log(step, instructor_run(self.hub, self.teacher, *step))
        self.result.phases_s["release"] = time.monotonic() - t

    def work(self) -> None:
        """Every student at once: the API ones in threads, the browser ones here; the Hub
        probed before and while they run."""
        probe = Probe(self.hub, self.names[0], self.result)
        probe.start()
        time.sleep(3)  # the idle baseline
        probe.busy.set()
        t = time.monotonic()
        api = [s for s in self.students if not s.browser]
        with ThreadPoolExecutor(max(1, len(api))) as pool:
            jobs = {s.name: pool.submit(_work, self.hub, s, self.kernels, self.lock) for s in api}
            if self.browser is not None:
                self.browser.work(self.hub, [s for s in self.students if s.browser])
            for s in api:
                try:
                    jobs[s.name].result()
                except Exception:
                    s.error = traceback.format_exc(limit=3)
        self.result.phases_s["students"] = time.monotonic() - t
        probe.busy.clear()
        time.sleep(2)
        probe.done.set()
        probe.join(40)
        for k in self.kernels.values():
            k.close()
        self.kernels.clear()

    def grade(self) -> None:
        """Collect, then autograde each submission alone (timed), feedback, export."""
        t = time.monotonic()
        self.log(("collect",), instructor_run(self.hub, self.teacher, "collect", course.ASSIGNMENT))
        if not self.per_student_autograde:  # one nbgrader for all (CI: its start-up once)
            self.log(
                ("autograde",),
                instructor_run(self.hub, self.teacher, "autograde", course.ASSIGNMENT, "--force"),
            )
        for s in self.students if self.per_student_autograde else []:
            if s.submitted:
                out = instructor_run(
                    self.hub,
                    self.teacher,
                    "autograde",
                    course.ASSIGNMENT,
                    "--student",
                    s.name,
                    "--force",
                )
                s.autograde_s = out["s"]
        self.result.phases_s["autograde"] = time.monotonic() - t
        if not any(s.submitted for s in self.students):
            return  # nothing to write feedback for (the students' errors say why)
        t = time.monotonic()
        for step in (
            ("generate_feedback", course.ASSIGNMENT, "--force"),
            ("release_feedback", course.ASSIGNMENT),
            ("export", "--to", "grades.csv"),
        ):
            self.log(step, instructor_run(self.hub, self.teacher, *step))
        self.teacher.close()
        self.teacher = None
        with open(self.course.course_dir / "grades.csv", newline="") as f:
            self.result.export = list(csv.DictReader(f))
        self.result.phases_s["feedback release"] = time.monotonic() - t

    def feedback(self) -> None:
        t = time.monotonic()
        api = [s for s in self.students if s.submitted and not s.browser]
        with ThreadPoolExecutor(8) as pool:
            list(pool.map(lambda s: _feedback(self.hub, s), api))
        if self.browser is not None:
            self.browser.feedback(self.hub, [s for s in self.students if s.browser])
        self.result.phases_s["feedback fetched"] = time.monotonic() - t
        _scores(self.course.course_dir, self.students)

    def stop(self) -> None:
        for k in [*self.kernels.values(), *([self.teacher] if self.teacher else [])]:
            try:
                k.ws.close()
            except Exception:
                pass
        if self.browser is not None:
            try:
                self.browser.close()
            except Exception:
                pass
        self.result.left = self.hub.stop()
        self.result.hub_log = self.hub.log_tail(20000)


def round_trip(
    root: Path,
    n_students: int,
    browser_students: int = 0,
    test_mode: bool = True,
    per_student_autograde: bool = True,
) -> Result:
    """Run the whole round trip in ``root``; everything started is stopped (even on an
    error), and :attr:`Result.left` names what had to be killed.

    ``per_student_autograde``: one ``nbgrader autograde --student`` per submission (each one
    timed), else one for all."""
    rt = RoundTrip(root, n_students, browser_students, test_mode, per_student_autograde)
    try:
        rt.servers()
        rt.release()
        rt.work()
        rt.grade()
        rt.feedback()
    finally:
        rt.stop()
    return rt.result


# -------------------------------------------------------------------------------------------
# The figures
# -------------------------------------------------------------------------------------------


def _median(xs) -> float:
    return statistics.median(xs) if xs else float("nan")


def _p95(xs) -> float:
    return sorted(xs)[int(0.95 * (len(xs) - 1))] if xs else float("nan")


def summary(result: Result) -> str:
    """The measured figures as markdown tables."""
    ss = result.students
    rows = [
        ("server start (all asked at once), s", [s.server_start_s for s in ss]),
        ("Run All in the student's kernel, s", [s.run_all_s for s in ss if s.run_all_s]),
        ("student kernel after Run All, RSS MB", [s.kernel_rss_mb for s in ss if s.kernel_rss_mb]),
        ("student kernel after Run All, USS MB", [s.kernel_uss_mb for s in ss if s.kernel_uss_mb]),
        ("autograde of one submission, s", [s.autograde_s for s in ss if s.autograde_s]),
    ]
    out = ["| what | median | min-max | n |", "|---|---|---|---|"]
    for what, xs in rows:
        if xs:
            out.append(f"| {what} | {_median(xs):.2f} | {min(xs):.2f}-{max(xs):.2f} | {len(xs)} |")
    out += [
        "",
        "| request | idle: median, p95 ms | while the students run: median, p95 ms | "
        "ratio of medians |",
        "|---|---|---|---|",
    ]
    for what, idle, busy in (
        ("Hub API (GET /hub/api/users/NAME)", result.idle_ms, result.busy_ms),
        (
            "a student's server (GET /user/NAME/api/status)",
            result.idle_server_ms,
            result.busy_server_ms,
        ),
    ):
        out.append(
            f"| {what} | {_median(idle):.0f}, {_p95(idle):.0f} | {_median(busy):.0f}, "
            f"{_p95(busy):.0f} | {_median(busy) / _median(idle):.1f} |"
        )
    out += ["", "phases: " + ", ".join(f"{k} {v:.0f} s" for k, v in result.phases_s.items())]
    return "\n".join(out)
