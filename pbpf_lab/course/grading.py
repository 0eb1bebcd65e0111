"""The graders' shared machinery: cases, a report that says which case failed and why.

A lab's check calls the student's function on cases, compares each answer with the library's
or with a hand-made value, and returns a :class:`Report`. The notebook's check cell shows the
report and asserts that it passed; a student reads, for every case, what was expected, what
came back and a hint that names the likely mistake::

    report = lab.check_repulsive_force(repulsive_force)
    report.show()
    assert report.passed, report.summary

A case is two halves that may run in different processes:

- its :class:`Call` runs the student's function (``probe(fn, *args)``: data and a function of
  this package, nothing secret) and gives an :class:`Attempt`: the answer made plain
  (:mod:`pbpf_lab.course.answers`), or what went wrong (not written yet, raised, ran past
  its time or memory limit, :mod:`pbpf_lab.course.limits`);
- its judge and diagnosis read the attempt where the expected value lives. In a student's
  notebook both halves run in the kernel; under ``nbgrader autograde`` the call runs in a
  sandbox process that holds no expected value, and the judge in the autograder
  (``pbpf_lab_instructor``).

A stub that still raises ``NotImplementedError`` fails every case with "not written yet";
any other exception fails its case with the exception's one-line message. Nothing here
prints: :meth:`Report.show` displays the report through IPython when there is one.
"""

from __future__ import annotations

import html
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .answers import Unreadable, to_plain
from .limits import Limits, OverTime, limited, over_memory_message, over_time_message

#: The limits of a case that names none.
DEFAULT_LIMITS = Limits()

#: What a judge returns: None when the answer is right, else a sentence saying how it is not.
Verdict = "str | None"


def direct(fn: Callable, *args, **kwargs):
    """The plainest probe: ``fn(*args, **kwargs)``."""
    return fn(*args, **kwargs)


@dataclass(frozen=True, eq=False)
class Call:
    """How a case calls the student's function: ``probe(fn, *args, **kwargs)``.

    ``probe`` is a module-level function of :mod:`pbpf_lab.course` (so the call can be
    sent to another process by reference) and ``args`` are data: a call carries the case's
    inputs, never its expected answer.
    """

    probe: Callable
    args: tuple = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __call__(self, fn: Callable):
        """Run the probe on ``fn``."""
        return self.probe(fn, *self.args, **dict(self.kwargs))


@dataclass(frozen=True)
class Attempt:
    """What came of calling the student's function on one case.

    Attributes
    ----------
    kind : str
        ``"answer"`` (``value`` holds it, plain), ``"not_written"``, ``"raised"``,
        ``"over_time"``, ``"over_memory"``, ``"unreadable"`` (an answer that is not plain
        data), or ``"lost"`` (the process running it died: the case could not be graded).
    value : object
        The plain answer, for ``"answer"``.
    message : str
        What went wrong, otherwise.
    """

    kind: str
    value: Any = None
    message: str = ""


NOT_WRITTEN = "not written yet: the function still raises NotImplementedError"


def answer_case(call: Call, fn: Callable, limits: Limits = DEFAULT_LIMITS) -> Attempt:
    """Run ``call`` on the student's ``fn`` within ``limits``; never raises (an interrupt
    from the keyboard excepted).

    Examples
    --------
    >>> answer_case(Call(direct, (2,)), lambda x: x * 2)
    Attempt(kind='answer', value=4, message='')
    >>> answer_case(Call(direct, (2,)), lambda x: x / 0).message
    'raised ZeroDivisionError: division by zero'
    """
    if not callable(fn):
        return Attempt("raised", message=f"expected a function, got {show_value(fn)}")
    try:
        # A warning the student's code raises (0/0 giving NaN) is its answer's business: the
        # answer is judged, the same in a kernel, in the sandbox and under pytest's -W error.
        with limited(limits), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = call(fn)
            value = to_plain(got)
    except NotImplementedError:
        return Attempt("not_written", message=NOT_WRITTEN)
    except OverTime:
        return Attempt("over_time", message=over_time_message(limits))
    except MemoryError:
        return Attempt("over_memory", message=over_memory_message(limits))
    except Unreadable as exc:
        return Attempt("unreadable", message=f"the answer is {exc}")
    except SystemExit:
        return Attempt("raised", message="raised SystemExit: the function tried to end the process")
    except RecursionError:
        return Attempt("raised", message="raised RecursionError: it calls itself without end")
    except Exception as exc:  # a student's bug is a failed case, with its message
        return Attempt("raised", message=f"raised {_one_line(exc)}")
    return Attempt("answer", value)


@dataclass(frozen=True)
class Mistake:
    """A known wrong answer's signature on one case: what that mistake returns here, and the
    hint that names it.
    """

    hint: str
    answer: Any


@dataclass(frozen=True, eq=False)
class Case:
    """One case of a check.

    Attributes
    ----------
    name : str
        What the case is, as a student reads it ("18 angles, off-centre marking").
    call : Call
        How the student's function is run on this case (data only).
    judge : callable
        ``judge(answer)`` returns None when the plain answer is right, else what is wrong
        with it (expected against got).
    hint : str
        What usually causes a failure here.
    diagnose : callable, optional
        ``diagnose(attempt)``: a hint naming the mistake this attempt shows (its signature:
        the answer a known mistake gives, an error it raises), or None; the hint otherwise.
    limits : Limits
        The case's time and memory.
    """

    name: str
    call: Call
    judge: Callable[[Any], str | None]
    hint: str = ""
    diagnose: Callable[[Attempt], str | None] | None = None
    limits: Limits = DEFAULT_LIMITS


def case(
    name: str,
    args: tuple,
    expected,
    compare: Callable | None = None,
    *,
    kwargs: dict | None = None,
    hint: str = "",
    mistakes: tuple[Mistake, ...] = (),
    diagnose: Callable[[Any, Any], str | None] | None = None,
    errors: tuple[tuple[str, str], ...] = (),
    limits: Limits = DEFAULT_LIMITS,
) -> Case:
    """A case that calls ``fn(*args, **kwargs)`` and compares the answer with ``expected``.

    ``compare(got, expected)`` returns None or a message; the default is :func:`close`. A
    wrong answer gets the hint of the mistake it shows: the first of ``mistakes`` whose
    answer it matches, else ``diagnose(got, expected)``'s; an error gets the hint of its
    type in ``errors`` (``(exception name, hint)``); otherwise ``hint``.

    Examples
    --------
    >>> c = case("one plus one", (1, 1), 2, mistakes=(Mistake("a - b, not a + b", 0),))
    >>> judge_attempt(c, answer_case(c.call, lambda a, b: a + b)).passed
    True
    >>> r = judge_attempt(c, answer_case(c.call, lambda a, b: a - b))
    >>> r.message, r.hint
    ('expected 2, got 0 (off by 2)', 'a - b, not a + b')
    """
    cmp = compare or close()
    named = bool(mistakes or diagnose or errors)
    return Case(
        name,
        Call(direct, tuple(args), dict(kwargs or {})),
        lambda got: cmp(got, expected),
        hint,
        _diagnosis(mistakes, cmp, expected, diagnose, errors) if named else None,
        limits,
    )


def _diagnosis(mistakes, compare, expected, diagnose, errors):
    def named(attempt: Attempt) -> str | None:
        if attempt.kind == "raised":
            return next((h for n, h in errors if attempt.message.startswith(f"raised {n}")), None)
        if attempt.kind != "answer":
            return None
        for m in mistakes:
            try:
                if compare(attempt.value, m.answer) is None:
                    return m.hint
            except Exception:  # a mistake's answer of another shape: not this mistake
                continue
        return diagnose(attempt.value, expected) if diagnose else None

    return named


@dataclass(frozen=True, eq=False)
class Spec:
    """A case before its expected value: its inputs, how to compare, what to tell.

    The labs' shown cases are specs in :mod:`pbpf_lab.course` whose expected values (and the
    answers of the mistakes they name) are stored in ``pbpf_lab/course/data/shown.npz``,
    worked out by the instructor's package (``pbpf_lab_instructor``): the package a student
    installs holds no implementation of an exercise. The hidden cases are specs in the
    instructor's package, valued there.

    Attributes
    ----------
    key : str
        A stable name for the stored values ("rotation_average/1").
    name : str
        What a student reads.
    args : tuple
        The student's function's arguments.
    compare : callable
        ``compare(got, expected)``: None or what is wrong.
    hint : str
        What usually causes a failure here.
    mistakes : tuple of (str, str)
        ``(mistake id, hint)``: known wrong answers whose answers on this case are stored
        with the expected value, under ``key#mistake id``.
    kwargs : dict
        Keyword arguments of the student's function.
    limits : Limits
    diagnose : callable, optional
        ``diagnose(got, expected)``: a hint for a wrong answer that shows a mistake the
        stored answers do not cover (a plane shifted, scaled), or None.
    errors : tuple of (str, str)
        ``(exception name, hint)`` for answers that raise.
    probe : callable
        How the function is called (:class:`Call`); default :func:`direct`. The stored
        values are the reference's answers through the same probe.
    """

    key: str
    name: str
    args: tuple
    compare: Callable
    hint: str = ""
    mistakes: tuple[tuple[str, str], ...] = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    limits: Limits = DEFAULT_LIMITS
    diagnose: Callable[[Any, Any], str | None] | None = None
    errors: tuple[tuple[str, str], ...] = ()
    probe: Callable = direct

    def call(self) -> Call:
        """How the case calls the student's function."""
        return Call(self.probe, tuple(self.args), dict(self.kwargs))

    def case(self, values: Mapping[str, Any]) -> Case:
        """The case, with its expected value and mistakes' answers from ``values``."""
        expected = values[self.key]
        mistakes = tuple(
            Mistake(hint, values[f"{self.key}#{m}"])
            for m, hint in self.mistakes
            if f"{self.key}#{m}" in values
        )
        cmp = self.compare
        return Case(
            self.name,
            self.call(),
            lambda got: cmp(got, expected),
            self.hint,
            _diagnosis(mistakes, cmp, expected, self.diagnose, self.errors),
            self.limits,
        )


def stored_values(path) -> dict[str, Any]:
    """Values written by ``numpy.savez`` (``key`` and ``key#mistake`` entries), as Python
    numbers and bools where they are scalars, arrays otherwise; a string holds a structured
    value as plain JSON (:func:`pbpf_lab.course.answers.encode`).
    """
    from .answers import decode

    out: dict[str, Any] = {}
    with np.load(path, allow_pickle=False) as data:
        for k in data.files:
            a = data[k]
            if a.dtype.kind == "U":
                out[k] = decode(str(a))
            else:
                out[k] = a.item() if a.ndim == 0 else a
    return out


def show_value(x, limit: int = 6) -> str:
    """A short, readable form of an answer: numbers rounded, long arrays cut.

    Examples
    --------
    >>> show_value(np.arange(10.0))
    'array of shape (10,): [0, 1, 2, 3, 4, 5, ...]'
    >>> show_value((0.1234567, "rotate"))
    "(0.1235, 'rotate')"
    """
    if isinstance(x, np.ndarray):
        flat = x.ravel()
        head = ", ".join(_num(v) for v in flat[:limit])
        more = ", ..." if flat.size > limit else ""
        return f"array of shape {x.shape}: [{head}{more}]"
    if isinstance(x, (float, np.floating)):
        return _num(x)
    if isinstance(x, (list, tuple)):
        items = [show_value(v, limit) for v in x[:limit]]
        if len(x) > limit:
            items.append("...")
        body = ", ".join(items)
        if isinstance(x, tuple):
            return f"({body}{',' if len(x) == 1 else ''})"
        return f"[{body}]"
    text = repr(x)
    return text if len(text) <= 120 else text[:117] + "..."


def _num(v) -> str:
    v = float(v)
    if math.isnan(v) or math.isinf(v):
        return str(v)
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.4g}"


def close(atol: float = 1e-9, rtol: float = 1e-6) -> Callable[[Any, Any], str | None]:
    """Compare numbers or arrays: same shape, every element within ``atol + rtol·|expected|``
    (NaN matches NaN).

    Examples
    --------
    >>> close(atol=0.01)(np.array([1.0, 2.0]), np.array([1.0, 2.005])) is None
    True
    >>> close()(np.array([1.0, 2.0]), np.array([1.0, 3.0]))
    'at index (1,) expected 3, got 2 (1 of 2 values off, the largest by 1)'
    """

    def compare(got, expected):
        try:
            g = np.asarray(got, dtype=float)
        except (TypeError, ValueError):
            return f"expected {show_value(expected)}, got {show_value(got)} (not numbers)"
        e = np.asarray(expected, dtype=float)
        if g.shape != e.shape:
            return f"expected shape {e.shape}, got shape {g.shape} ({show_value(got)})"
        both_nan = np.isnan(g) & np.isnan(e)
        diff = np.where(both_nan, 0.0, np.abs(g - e))
        diff = np.where(np.isnan(diff), np.inf, diff)
        bad = diff > atol + rtol * np.abs(np.nan_to_num(e))
        if not bad.any():
            return None
        if e.ndim == 0:
            return f"expected {show_value(expected)}, got {show_value(got)} (off by {_num(diff)})"
        worst = np.unravel_index(int(np.argmax(np.where(bad, diff, -1.0))), e.shape)
        at = tuple(int(i) for i in worst)
        return (
            f"at index {at} expected {_num(e[worst])}, got {_num(g[worst])} "
            f"({int(bad.sum())} of {e.size} values off, the largest by {_num(diff[worst])})"
        )

    return compare


def equal(got, expected) -> str | None:
    """Compare with ``==`` (for flags, strings, counts).

    Examples
    --------
    >>> equal(True, False)
    'expected False, got True'
    """
    same = got == expected
    if isinstance(same, np.ndarray):
        same = same.all()
    return None if bool(same) else f"expected {show_value(expected)}, got {show_value(got)}"


@dataclass(frozen=True)
class CaseResult:
    """How one case went.

    Attributes
    ----------
    name : str
    status : str
        ``"passed"``, ``"failed"`` or ``"ungraded"`` (the case could not be run: its answer
        was lost with the process running it).
    got : str
        The answer, shortened (empty when there was none).
    message : str
        What was wrong ("" when it passed).
    hint : str
        The likely mistake.
    """

    name: str
    status: str
    got: str
    message: str
    hint: str

    @property
    def passed(self) -> bool:
        """Whether the case passed."""
        return self.status == "passed"


def judge_attempt(c: Case, attempt: Attempt) -> CaseResult:
    """The verdict on one attempt at case ``c``: judged, and the mistake named."""
    if attempt.kind == "lost":
        return CaseResult(c.name, "ungraded", "", attempt.message, "")
    if attempt.kind != "answer":
        return CaseResult(c.name, "failed", "", attempt.message, _hint(c, attempt))
    try:
        verdict = c.judge(attempt.value)
    except Exception as exc:
        verdict = f"the answer could not be read: {_one_line(exc)}"
    got = show_value(attempt.value)
    if verdict is None:
        return CaseResult(c.name, "passed", got, "", "")
    return CaseResult(c.name, "failed", got, verdict, _hint(c, attempt))


def _hint(c: Case, attempt: Attempt) -> str:
    if c.diagnose is not None:
        try:
            named = c.diagnose(attempt)
        except Exception:  # a diagnosis is a courtesy: never a reason to fail differently
            named = None
        if named:
            return named
    return c.hint


#: What the notebook says under a failed check: Run All stops at the first error.
RUN_ALL_NOTE = (
    "Run All stops at the first check that fails, and the cells below it wait: write the "
    "function above, run its cell (Shift+Enter), then this one, and go on from here."
)


@dataclass(frozen=True)
class Report:
    """The result of a check: every case with its verdict.

    Attributes
    ----------
    title : str
        What was checked (the student's function).
    results : tuple of CaseResult
    note : str
        A sentence added under a failed report (where to go on from).
    """

    title: str
    results: tuple[CaseResult, ...] = field(default_factory=tuple)
    note: str = ""

    @property
    def passed(self) -> bool:
        """Whether every case passed (a check with no case has not passed)."""
        return bool(self.results) and all(r.passed for r in self.results)

    @property
    def failed(self) -> tuple[CaseResult, ...]:
        """The cases that did not pass (failed or ungraded)."""
        return tuple(r for r in self.results if not r.passed)

    @property
    def ungraded(self) -> tuple[CaseResult, ...]:
        """The cases that could not be run (their process died)."""
        return tuple(r for r in self.results if r.status == "ungraded")

    @property
    def summary(self) -> str:
        """One paragraph: how many cases passed, and the first failure in full."""
        n, bad = len(self.results), self.failed
        if not bad:
            return f"{self.title}: all {n} cases pass"
        first = bad[0]
        hint = f" Hint: {_sentence(first.hint)}" if first.hint else ""
        note = f" {self.note}" if self.note else ""
        return (
            f"{self.title}: {len(bad)} of {n} cases fail. First: {first.name}: "
            f"{first.message}.{hint}{note}"
        )

    def __add__(self, other: Report) -> Report:
        """Both reports' cases under this one's title."""
        return Report(self.title, self.results + other.results, self.note or other.note)

    def __str__(self) -> str:
        """The report as text, a line per case."""
        lines = [
            f"{self.title}: {len(self.results) - len(self.failed)} of "
            f"{len(self.results)} cases pass"
        ]
        for r in self.results:
            mark = {"passed": "ok  ", "failed": "FAIL"}.get(r.status, "N/A ")
            lines.append(f"  {mark} {r.name}" + ("" if r.passed else f": {r.message}"))
            if not r.passed and r.hint:
                lines.append(f"       hint: {r.hint}")
        if self.note and not self.passed:
            lines.append(self.note)
        return "\n".join(lines)

    __repr__ = __str__

    def _repr_html_(self) -> str:
        ok = len(self.results) - len(self.failed)
        colour = "#1a7f37" if self.passed else "#cf222e"
        rows = []
        for r in self.results:
            mark = {
                "passed": "<span style='color:#1a7f37'>&#10003;</span>",
                "failed": "<span style='color:#cf222e'>&#10007;</span>",
            }.get(r.status, "<span style='color:#9a6700'>?</span>")
            what = "" if r.passed else html.escape(r.message)
            hint = "" if r.passed else html.escape(r.hint)
            rows.append(
                f"<tr><td>{mark}</td><td>{html.escape(r.name)}</td>"
                f"<td style='text-align:left'>{what}</td>"
                f"<td style='text-align:left'><i>{hint}</i></td></tr>"
            )
        note = (
            f"<p style='margin:0.3em 0'>{html.escape(self.note)}</p>"
            if self.note and not self.passed
            else ""
        )
        return (
            f"<div><b style='color:{colour}'>{html.escape(self.title)}: {ok} of "
            f"{len(self.results)} cases pass</b><table><tr><th></th><th>case</th>"
            f"<th>what went wrong</th><th>hint</th></tr>{''.join(rows)}</table>{note}</div>"
        )

    def show(self) -> None:
        """Display the report in a notebook (a table); outside IPython, do nothing."""
        try:
            from IPython.display import display
        except ImportError:  # pragma: no cover - IPython comes with every notebook
            return
        display(self)


def run_check(title: str, fn: Callable, cases: list[Case], *, note: str = RUN_ALL_NOTE) -> Report:
    """Run ``fn`` on every case here, in this process, each within its limits, and judge
    each answer.

    A function that raises ``NotImplementedError`` fails every case at once ("not written
    yet"); another exception fails its own case with the exception named.

    Examples
    --------
    >>> r = run_check("double", lambda x: 2 * x, [case("two", (2,), 4), case("three", (3,), 7)])
    >>> r.passed, [x.passed for x in r.results]
    (False, [True, False])
    >>> def stub(x):
    ...     raise NotImplementedError()
    >>> print(run_check("double", stub, [case("two", (2,), 4)], note="").summary)
    ... # doctest: +ELLIPSIS
    double: 1 of 1 cases fail. First: two: not written yet: ... raises NotImplementedError.
    """
    results: list[CaseResult] = []
    if _unjudged_autograde():
        results.append(CaseResult("graded by the autograder", "failed", "", NO_JUDGE, ""))
    for k, c in enumerate(cases):
        attempt = answer_case(c.call, fn, c.limits)
        if attempt.kind == "not_written":
            results += [CaseResult(x.name, "failed", "", NOT_WRITTEN, x.hint) for x in cases[k:]]
            break
        results.append(judge_attempt(c, attempt))
    return Report(title, tuple(results), note)


#: What a check says under ``nbgrader autograde`` when the course's config lacks the judge.
NO_JUDGE = (
    "not graded: this course's nbgrader_config.py does not run pbpf-lab's judge, so a check "
    "in the notebook's kernel cannot be trusted (add pbpf_lab_instructor.nbgrader."
    "configure(c); docs/course.md)"
)


def _unjudged_autograde() -> bool:
    import os

    autograde = os.environ.get("NBGRADER_EXECUTION") == "autograde"
    return autograde and os.environ.get("PBPF_LAB_JUDGE") != "1"


def _sentence(text: str) -> str:
    return text if text.endswith((".", "?", "!")) else text + "."


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
