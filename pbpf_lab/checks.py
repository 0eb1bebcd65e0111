"""Small validators shared by the settings dataclasses and the stage functions.

Each raises the typed error it is given (a :class:`~pbpf_lab.errors.InputError` subclass)
with a message that names the offending parameter and its value, so the command line can
print it as is, and returns the value in its proper type (a float, an int). A settings
dataclass stores what the validator returned, never what it was given, through
:func:`setting`: ``SceneSettings(floor_level="0.5").floor_level`` is the float 0.5.
"""

from __future__ import annotations

import math
import operator
import os
import stat
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .errors import InputError, SettingsError
from .output import printable

#: Longest text of a value a message shows, characters.
_SHOWN_CHARS = 60


def describe(value: Any) -> str:
    """A short text of ``value`` for an error message, whatever it is.

    ``repr`` itself can fail (an integer of over 4300 digits raises ``ValueError``) or run
    for pages (a long list); this never fails and stays under a line.

    Examples
    --------
    >>> describe(10**5000)
    'an integer of 5001 digits'
    >>> describe("x" * 100)[-5:]
    'xx...'
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        k = int(value.bit_length() * math.log10(2))  # the digits are k or k + 1
        return f"an integer of {k + 1 if abs(value) >= 10**k else k} digits"
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still described
        return f"a {type(value).__name__}"
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def finite(name: str, value: object, error: type[InputError] = SettingsError) -> float:
    """Return ``value`` as a float, or raise ``error`` if it is not a finite number.

    A number is a real scalar (an int, a float, a numpy scalar or 0-d array, or text such
    as ``"0.5"``); ``True``, an array of several values, a complex number are not.
    """
    if _is_bool(value) or (isinstance(value, np.ndarray) and value.ndim > 0):
        raise error(f"{name} must be a number, got {describe(value)}")
    try:
        x = float(value)  # type: ignore[arg-type]  # whatever float() refuses is said below
    except (TypeError, ValueError):
        raise error(f"{name} must be a number, got {describe(value)}") from None
    except OverflowError:  # an integer beyond a float's range
        raise error(f"{name} must be finite, got {describe(value)}") from None
    if not math.isfinite(x):
        raise error(f"{name} must be finite, got {x}")
    return x


def positive(name: str, value: float, error: type[InputError] = SettingsError) -> float:
    """Return ``value`` as a float, or raise ``error`` unless it is finite and > 0."""
    x = finite(name, value, error)
    if x <= 0:
        raise error(f"{name} must be > 0, got {x:g}")
    return x


def non_negative(name: str, value: float, error: type[InputError] = SettingsError) -> float:
    """Return ``value`` as a float, or raise ``error`` unless it is finite and >= 0."""
    x = finite(name, value, error)
    if x < 0:
        raise error(f"{name} must be >= 0, got {x:g}")
    return x


def in_range(
    name: str, value: float, lo: float, hi: float, error: type[InputError] = SettingsError
) -> float:
    """Return ``value`` as a float, or raise ``error`` unless ``lo <= value <= hi``."""
    x = finite(name, value, error)
    if not lo <= x <= hi:
        raise error(f"{name} must be in [{lo:g}, {hi:g}], got {x:g}")
    return x


def integer(
    name: str,
    value: int,
    lo: int = 0,
    hi: int | None = None,
    error: type[InputError] = SettingsError,
) -> int:
    """Return ``value`` as an int, or raise ``error`` unless it is an integer in ``[lo, hi]``.

    An integer is an int or a numpy integer (0-d arrays too), never a bool or a float.
    """
    if _is_bool(value) or (isinstance(value, np.ndarray) and value.ndim > 0):
        raise error(f"{name} must be an integer, got {describe(value)}")
    try:
        n = operator.index(value)
    except TypeError:
        raise error(f"{name} must be an integer, got {describe(value)}") from None
    if n < lo or (hi is not None and n > hi):
        bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise error(f"{name} must be an integer {bound}, got {describe(n)}")
    return n


def point(
    name: str, value: Any, error: type[InputError] = SettingsError, bound: float = 1e8
) -> tuple[float, float]:
    """Return ``value`` as a pair of floats ``(x, y)``, each finite and within ``bound`` in
    magnitude, or raise ``error``.

    Examples
    --------
    >>> point("goal_m", ("0.5", 2))
    (0.5, 2.0)
    """
    try:
        x, y = value
    except (TypeError, ValueError):
        raise error(f"{name} must be a pair (x, y), got {describe(value)}") from None
    out = tuple(in_range(f"{name} {c}", v, -bound, bound, error) for c, v in (("x", x), ("y", y)))
    return out[0], out[1]


def boolean(name: str, value: bool, error: type[InputError] = SettingsError) -> bool:
    """Return ``value``, or raise ``error`` unless it is ``True`` or ``False`` (numpy's too)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise error(f"{name} must be True or False, got {describe(value)}")


def one_of(
    name: str, value: str, choices: Sequence[str], error: type[InputError] = SettingsError
) -> str:
    """Return ``value``, or raise ``error`` unless it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise error(f"{name} must be one of {', '.join(choices)}; got {describe(value)}")
    return value


def setting(obj: Any, name: str, check: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
    """Validate the field ``name`` of a frozen dataclass and store the validated value.

    ``check(name, value, *args, **kwargs)`` is one of this module's validators; what it
    returns (the value as a float, an int, ...) replaces the field, so a setting never keeps
    a string or a numpy scalar it was given.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Knob:
    ...     gain: float = 1.0
    ...     def __post_init__(self):
    ...         setting(self, "gain", positive)
    >>> Knob("2.5").gain
    2.5
    """
    object.__setattr__(obj, name, check(name, getattr(obj, name), *args, **kwargs))


def read_regular_file(
    path: str | os.PathLike, max_bytes: int, error: type[Exception], what: str = "file"
) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``, or ``error`` saying why not.

    A FIFO would block for ever and ``/dev/zero`` never ends, so anything but a regular file
    is refused before it is read (opened without blocking, then checked); a file larger
    than ``max_bytes`` is refused from its size, and one that grows past it while being
    read, when it does.
    """
    shown = printable(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(f"{what} not found: {shown}") from None
    except OSError as exc:
        raise error(f"cannot read {what} {shown}: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_size > max_bytes:
        os.close(fd)
        if not stat.S_ISREG(st.st_mode):
            raise error(f"not a file: {shown} (the {what} must be a regular file)")
        raise error(
            f"{what} {shown} is too large: {st.st_size} bytes, over the limit of {max_bytes}"
        )
    with os.fdopen(fd, "rb") as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"cannot read {what} {shown}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{what} {shown} grew past the limit of {max_bytes} bytes while read")
    return data


def generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """``rng`` as a :class:`numpy.random.Generator`: None (fresh entropy), a seed (an integer
    >= 0), a :class:`~numpy.random.SeedSequence` or a Generator; else :class:`SettingsError`.

    Examples
    --------
    >>> float(generator(0).random()) == float(np.random.default_rng(0).random())
    True
    """
    if isinstance(rng, bool) or not (
        rng is None
        or isinstance(rng, (int, np.integer, np.random.Generator, np.random.SeedSequence))
    ):
        raise SettingsError(
            f"{name} must be None, a seed (an integer >= 0) or a "
            f"numpy.random.Generator, got {describe(rng)}"
        )
    if isinstance(rng, (int, np.integer)) and rng < 0:
        raise SettingsError(f"{name} must be a seed >= 0, got {describe(rng)}")
    return np.random.default_rng(rng)


def plane_tiles(
    tile_absmax: Any, shape: tuple[int, int], tile_px: Any, error: type[InputError] = InputError
) -> np.ndarray:
    """Return ``tile_absmax`` as a C-contiguous float32 array, or raise ``error`` unless it
    tiles a plane of ``shape`` by ``tile_px`` px (shape ``(ceil(h / tile_px), ceil(w /
    tile_px))``).
    """
    tiles = np.asarray(tile_absmax)
    ok = isinstance(tile_px, (int, np.integer)) and not isinstance(tile_px, bool) and tile_px >= 1
    if not ok or tiles.shape != (-(-shape[0] // tile_px), -(-shape[1] // tile_px)):
        raise error(
            f"tile_absmax of shape {tiles.shape} does not tile a {shape[1]} x "
            f"{shape[0]} plane by {describe(tile_px)} px"
        )
    return np.ascontiguousarray(tiles, dtype=np.float32)


def path_points(path_m: Any, error: type[InputError] = InputError) -> np.ndarray:
    """``path_m`` as a float array of shape (n, 2), n >= 1, every point finite; else ``error``."""
    try:
        p = np.asarray(path_m, dtype=float)
    except (TypeError, ValueError):
        raise error("path must be a list of (x, y) points in metres") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1:
        raise error(f"path must have shape (n, 2) with n >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise error("path contains NaN or infinite points")
    return p
