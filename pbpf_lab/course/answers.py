"""A student's answer as plain data, and its form on the wire between processes.

A check judges what a student's function returned. The answer is first made *plain*:
numbers, booleans, strings, None, numeric arrays, and lists, tuples and dicts of them. The
judge then sees the same thing whether the function ran in the student's kernel or in the
autograder's sandbox, and an answer cannot carry behaviour (an object whose ``__eq__``
always says yes, a ``__float__`` that reads the grader): anything else is not readable.

On the wire (the sandbox's pipe to the autograder) plain data is JSON, arrays as dtype,
shape and base64 bytes. :func:`decode` accepts only what :func:`encode` writes, with a
size limit: the autograder never unpickles what the student's process sends.
"""

from __future__ import annotations

import base64
import json
import math
from typing import Any

import numpy as np

#: The largest answer accepted, in array elements (all arrays of an answer together).
MAX_ELEMENTS = 20_000_000
#: Nesting deeper than this is not an answer the labs ask for.
MAX_DEPTH = 8
#: The array element kinds an answer may hold: bool, signed and unsigned int, float.
KINDS = "biuf"


class Unreadable(ValueError):
    """An answer that is not plain data (see the module docstring)."""


def to_plain(x: Any) -> Any:
    """``x`` as plain data: a new object that shares nothing with ``x``.

    numpy scalars become Python numbers, arrays are copied (object arrays of numbers become
    float arrays), tuples stay tuples. Raises :class:`Unreadable` for anything else.

    Examples
    --------
    >>> to_plain((np.float32(0.5), [1, True], {"a": None}))
    (0.5, [1, True], {'a': None})
    >>> to_plain(object())
    Traceback (most recent call last):
    ...
    pbpf_lab.course.answers.Unreadable: an object, not numbers, arrays, lists or tuples
    """
    budget = [MAX_ELEMENTS]
    return _plain(x, 0, budget)


def _plain(x, depth, budget):  # noqa: C901 - one branch per kind of plain data
    if depth > MAX_DEPTH:
        raise Unreadable(f"nested more than {MAX_DEPTH} deep")
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, int):  # an int subclass (an enum, a student's class) made a plain int
        return int(x)
    if isinstance(x, float):
        return float(x)
    if isinstance(x, np.generic):
        if x.dtype.kind == "b":
            return bool(x)
        if x.dtype.kind in "iu":
            return int(x)
        if x.dtype.kind == "f":
            return float(x)
        raise Unreadable(f"a numpy {x.dtype} scalar, not a number")
    if isinstance(x, np.ndarray):
        a = x
        if a.dtype.kind == "O":
            try:
                a = a.astype(float)
            except (TypeError, ValueError):
                raise Unreadable("an array of objects, not of numbers") from None
        if a.dtype.kind not in KINDS:
            raise Unreadable(f"an array of {a.dtype}, not of numbers")
        budget[0] -= a.size
        if budget[0] < 0:
            raise Unreadable(f"more than {MAX_ELEMENTS} numbers")
        return np.array(a, copy=True, order="C")
    if isinstance(x, (list, tuple)):
        budget[0] -= len(x)
        if budget[0] < 0:
            raise Unreadable(f"more than {MAX_ELEMENTS} items")
        items = [_plain(v, depth + 1, budget) for v in x]
        return tuple(items) if isinstance(x, tuple) else items
    if isinstance(x, dict):
        if not all(isinstance(k, str) for k in x):
            raise Unreadable("a dict whose keys are not all strings")
        return {k: _plain(v, depth + 1, budget) for k, v in x.items()}
    name = type(x).__name__
    article = "an" if name[:1].lower() in "aeiou" else "a"
    raise Unreadable(f"{article} {name}, not numbers, arrays, lists or tuples")


def encode(x: Any) -> str:
    """Plain data (from :func:`to_plain`) as one line of JSON.

    Examples
    --------
    >>> decode(encode((1, [np.arange(3.0)], {"k": float("nan")})))
    (1, [array([0., 1., 2.])], {'k': nan})
    """
    return json.dumps(_enc(x), allow_nan=True, separators=(",", ":"))


def _enc(x):
    if isinstance(x, np.ndarray):
        return {"$nd": [x.dtype.str, list(x.shape), base64.b64encode(x.tobytes()).decode()]}
    if isinstance(x, tuple):
        return {"$tuple": [_enc(v) for v in x]}
    if isinstance(x, list):
        return [_enc(v) for v in x]
    if isinstance(x, dict):
        return {"$dict": [[k, _enc(v)] for k, v in x.items()]}
    return x


def decode(text: str, max_bytes: int = 64 * 2**20) -> Any:
    """What :func:`encode` wrote; raises :class:`Unreadable` for anything else."""
    if len(text) > max_bytes:
        raise Unreadable(f"an answer of more than {max_bytes // 2**20} MB")
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise Unreadable(f"not JSON: {exc}") from None
    return _dec(raw, 0, [MAX_ELEMENTS])


def _dec(x, depth, budget):  # noqa: C901 - one branch per tag
    if depth > MAX_DEPTH + 2:
        raise Unreadable("nested too deep")
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, (int, float)):
        return x
    if isinstance(x, list):
        return [_dec(v, depth + 1, budget) for v in x]
    if isinstance(x, dict) and len(x) == 1:
        ((tag, body),) = x.items()
        if tag == "$tuple" and isinstance(body, list):
            return tuple(_dec(v, depth + 1, budget) for v in body)
        if tag == "$dict" and isinstance(body, list):
            out = {}
            for pair in body:
                if not (isinstance(pair, list) and len(pair) == 2 and isinstance(pair[0], str)):
                    raise Unreadable("a malformed dict")
                out[pair[0]] = _dec(pair[1], depth + 1, budget)
            return out
        if tag == "$nd" and isinstance(body, list) and len(body) == 3:
            return _array(*body, budget)
    raise Unreadable("an unknown kind of value")


def _array(dtype, shape, data, budget):
    try:
        dt = np.dtype(dtype)
    except TypeError:
        raise Unreadable(f"an unknown dtype {dtype!r}") from None
    if dt.kind not in KINDS or dt.fields is not None or dt.subdtype is not None:
        raise Unreadable(f"an array of {dt}")
    if not (isinstance(shape, list) and all(isinstance(n, int) and n >= 0 for n in shape)):
        raise Unreadable("a malformed array shape")
    n = math.prod(shape)
    budget[0] -= n
    if budget[0] < 0 or len(shape) > 32:
        raise Unreadable(f"more than {MAX_ELEMENTS} numbers")
    try:
        raw = base64.b64decode(data, validate=True)
    except (ValueError, TypeError):
        raise Unreadable("malformed array bytes") from None
    if len(raw) != n * dt.itemsize:
        raise Unreadable("an array whose bytes do not match its shape")
    return np.frombuffer(raw, dtype=dt).reshape(shape).copy()
