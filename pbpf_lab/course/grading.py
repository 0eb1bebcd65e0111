"""The graders' shared machinery: cases, a report that says which case failed and why.

A lab's check calls the student's function on cases (the ones the text shows and hidden
ones), compares each answer with the library's or with a hand-made value, and returns a
:class:`Report`. The notebook's grade cell shows the report and asserts that it passed, so
nbgrader's autograder scores the cell by whether it raised, and a student reads, for every
case, what was expected, what came back and a hint::

    report = lab.check_repulsive_force(repulsive_force)
    report.show()
    assert report.passed, report.summary

A stub that still raises ``NotImplementedError`` fails every case with "not written yet";
any other exception fails its case with the exception's one-line message. Nothing here
prints: :meth:`Report.show` displays the report through IPython when there is one.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: What a judge returns: None when the answer is right, else a sentence saying how it is not.
Verdict = "str | None"


@dataclass(frozen=True)
class Case:
    """One case of a check.

    Attributes
    ----------
    name : str
        What the case is, as a student reads it ("18 angles, off-centre marking").
    call : callable
        ``call(fn)`` runs the student's function on this case and returns its answer.
    judge : callable
        ``judge(answer)`` returns None when the answer is right, else what is wrong with it
        (expected against got).
    hint : str
        What usually causes a failure here.
    """

    name: str
    call: Callable[[Callable], Any]
    judge: Callable[[Any], str | None]
    hint: str = ""


def case(
    name: str,
    args: tuple,
    expected,
    compare: Callable | None = None,
    *,
    kwargs: dict | None = None,
    hint: str = "",
) -> Case:
    """A case that calls ``fn(*args, **kwargs)`` and compares the answer with ``expected``.

    ``compare(got, expected)`` returns None or a message; the default is :func:`close`.

    Examples
    --------
    >>> c = case("one plus one", (1, 1), 2)
    >>> c.judge(c.call(lambda a, b: a + b)) is None
    True
    >>> c.judge(c.call(lambda a, b: a - b))
    'expected 2, got 0 (off by 2)'
    """
    cmp = compare or close()
    kw = dict(kwargs or {})
    return Case(name, lambda fn: fn(*args, **kw), lambda got: cmp(got, expected), hint)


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
    """How one case went: passed or not, the answer, and what was wrong."""

    name: str
    passed: bool
    got: str
    message: str
    hint: str


@dataclass(frozen=True)
class Report:
    """The result of a check: every case with its verdict.

    Attributes
    ----------
    title : str
        What was checked (the student's function).
    results : tuple of CaseResult
    """

    title: str
    results: tuple[CaseResult, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """Whether every case passed (a check with no case has not passed)."""
        return bool(self.results) and all(r.passed for r in self.results)

    @property
    def failed(self) -> tuple[CaseResult, ...]:
        return tuple(r for r in self.results if not r.passed)

    @property
    def summary(self) -> str:
        """One paragraph: how many cases passed, and the first failure in full."""
        n, bad = len(self.results), self.failed
        if not bad:
            return f"{self.title}: all {n} cases pass"
        first = bad[0]
        hint = f" Hint: {first.hint}" if first.hint else ""
        return (
            f"{self.title}: {len(bad)} of {n} cases fail. First: {first.name}: "
            f"{first.message}.{hint}"
        )

    def __add__(self, other: Report) -> Report:
        return Report(self.title, self.results + other.results)

    def __str__(self) -> str:
        lines = [
            f"{self.title}: {len(self.results) - len(self.failed)} of "
            f"{len(self.results)} cases pass"
        ]
        for r in self.results:
            mark = "ok  " if r.passed else "FAIL"
            lines.append(f"  {mark} {r.name}" + ("" if r.passed else f": {r.message}"))
            if not r.passed and r.hint:
                lines.append(f"       hint: {r.hint}")
        return "\n".join(lines)

    __repr__ = __str__

    def _repr_html_(self) -> str:
        ok = len(self.results) - len(self.failed)
        colour = "#1a7f37" if self.passed else "#cf222e"
        rows = []
        for r in self.results:
            mark = (
                "<span style='color:#1a7f37'>&#10003;</span>"
                if r.passed
                else "<span style='color:#cf222e'>&#10007;</span>"
            )
            what = "" if r.passed else html.escape(r.message)
            hint = "" if r.passed else html.escape(r.hint)
            rows.append(
                f"<tr><td>{mark}</td><td>{html.escape(r.name)}</td>"
                f"<td style='text-align:left'>{what}</td>"
                f"<td style='text-align:left'><i>{hint}</i></td></tr>"
            )
        return (
            f"<div><b style='color:{colour}'>{html.escape(self.title)}: {ok} of "
            f"{len(self.results)} cases pass</b><table><tr><th></th><th>case</th>"
            f"<th>what went wrong</th><th>hint</th></tr>{''.join(rows)}</table></div>"
        )

    def show(self) -> None:
        """Display the report in a notebook (a table); outside IPython, do nothing."""
        try:
            from IPython.display import display
        except ImportError:  # pragma: no cover - IPython comes with every notebook
            return
        display(self)


NOT_WRITTEN = "not written yet: the function still raises NotImplementedError"


def run_check(title: str, fn: Callable, cases: list[Case], *, hidden: bool = False) -> Report:
    """Run ``fn`` on every case and judge each answer (``hidden``: the cases a student does
    not see; the title says so).

    A function that raises ``NotImplementedError`` fails every case at once ("not written
    yet"); another exception fails its own case with the exception named.

    Examples
    --------
    >>> r = run_check("double", lambda x: 2 * x, [case("two", (2,), 4), case("three", (3,), 7)])
    >>> r.passed, [x.passed for x in r.results]
    (False, [True, False])
    >>> def stub(x):
    ...     raise NotImplementedError()
    >>> print(run_check("double", stub, [case("two", (2,), 4)]).summary)  # doctest: +ELLIPSIS
    double: 1 of 1 cases fail. First: two: not written yet: ... raises NotImplementedError.
    """
    if hidden:
        title += " (hidden cases)"
    if not callable(fn):
        msg = f"expected a function, got {show_value(fn)}"
        return Report(title, tuple(CaseResult(c.name, False, "", msg, c.hint) for c in cases))
    results = []
    for k, c in enumerate(cases):
        try:
            got = c.call(fn)
        except NotImplementedError:
            results += [CaseResult(x.name, False, "", NOT_WRITTEN, x.hint) for x in cases[k:]]
            break
        except Exception as exc:  # a student's bug is a failed case, with its message
            results.append(CaseResult(c.name, False, "", f"raised {_one_line(exc)}", c.hint))
            continue
        try:
            verdict = c.judge(got)
        except Exception as exc:
            verdict = f"the answer could not be read: {_one_line(exc)}"
        results.append(CaseResult(c.name, verdict is None, show_value(got), verdict or "", c.hint))
    return Report(title, tuple(results))


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
