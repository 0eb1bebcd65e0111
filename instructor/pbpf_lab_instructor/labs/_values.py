"""The values of a lab's cases: expected answers and the answers of the mistakes they name.

A lab (:class:`Lab`) has families of cases, one per checked function: the shown specs (in
:mod:`pbpf_lab.course`), the hidden specs (here), the reference implementation that gives
the expected answers and an implementation of each mistake the cases name. The shown values
are stored in the student package; the hidden ones are worked out when the autograder needs
them.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pbpf_lab.course.answers import encode, to_plain
from pbpf_lab.course.grading import Case, Spec


def values_of(specs: list[Spec], reference: Callable, mistakes: dict | None) -> dict:
    """``{key: expected, key#mistake: its answer}`` for every spec: the reference's answer and
    each named mistake's (an implementation with the student's signature), through the
    spec's own call. A mistake that raises here, or answers right, has no entry.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a mistake's 0/0 is its answer (NaN)
        return _values_of(specs, reference, mistakes)


def _values_of(specs, reference, mistakes) -> dict:
    out = {}
    for s in specs:
        call = s.call()
        expected = out[s.key] = to_plain(call(reference))
        for m, _ in s.mistakes:
            try:
                v = to_plain(call((mistakes or {})[m]))
            except Exception:  # this mistake raises on this case: nothing to match
                continue
            if s.compare(v, expected) is not None:
                out[f"{s.key}#{m}"] = v
    return out


def storable(value) -> np.ndarray:
    """A value as ``numpy.savez`` stores it: large float arrays as float32 (every check
    that compares arrays has a tolerance far above float32's rounding).
    """
    if isinstance(value, (tuple, list, dict)) and not _numeric_sequence(value):
        return np.array(encode(value))  # structured: plain JSON (decoded on loading)
    a = np.asarray(value)
    if a.dtype.kind == "f" and a.size >= 100:
        return a.astype(np.float32)
    return a


def _numeric_sequence(value) -> bool:
    try:
        return np.asarray(value).dtype.kind in "biuf"
    except ValueError:
        return False


@dataclass(frozen=True)
class Family:
    """The cases of one checked function."""

    shown: Callable[[], list[Spec]]
    hidden: Callable[[], list[Spec]]
    reference: Callable
    mistakes: dict | None = None


@dataclass(frozen=True, eq=False)
class Lab:
    """A lab's families of spec-valued cases, by name."""

    notebook: str
    families: dict

    def family(self, name: str) -> Family:
        """The family ``name``."""
        return Family(*self.families[name])

    def shown_values(self) -> dict:
        """The values of every family's shown cases (what ``shown.npz`` stores)."""
        out = {}
        for name in self.families:
            f = self.family(name)
            out.update(values_of(f.shown(), f.reference, f.mistakes))
        return out

    def hidden_cases(self, name: str) -> list[Case]:
        """The hidden cases of family ``name``, valued (worked out once per process)."""
        return list(_hidden(self, name))


@functools.cache
def _hidden(lab: Lab, name: str) -> tuple[Case, ...]:
    f = lab.family(name)
    specs = f.hidden()
    values = values_of(specs, f.reference, f.mistakes)
    return tuple(s.case(values) for s in specs)
