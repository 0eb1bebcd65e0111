"""numba set-up for the compiled kernels (:mod:`pbpf_lab.rollout`, :mod:`pbpf_lab.radius`, the
peaks of :mod:`pbpf_lab.correlation`, DC in :mod:`pbpf_lab.metrics`, and others).

One place decides how they are compiled and cached. Compiled code is stored beside the
module in ``__pycache__``, or, when the package is installed read-only, in the user's cache
folder (``~/.cache/numba``, or ``$XDG_CACHE_HOME/numba``; numba falls back silently). If
neither is writable numba refuses ``cache=True`` when the function is decorated; :func:`njit`
then compiles without a cache: everything works, and the first call in each process pays the
full compilation instead of a cache load.
"""

from __future__ import annotations

import numba


def njit(fn=None, *, fastmath: bool = False):
    """``numba.njit(cache=True)(fn)``, or uncached when no cache folder is writable.

    ``fastmath=True`` lets LLVM vectorise reductions (a running max, a sum) by assuming no
    NaN or infinity: only for kernels whose inputs were checked finite. Use it as
    ``@njit(fastmath=True)``.

    Examples
    --------
    >>> twice = njit(lambda x: 2 * x)
    >>> twice(21)
    42
    """
    if fn is None:
        return lambda f: njit(f, fastmath=fastmath)
    try:
        return numba.njit(cache=True, fastmath=fastmath)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(cache=False, fastmath=fastmath)(fn)


def is_cached(kernel) -> bool:
    """Whether a kernel made by :func:`njit` is cached on disk (never with
    ``NUMBA_DISABLE_JIT=1``, where a kernel is the plain Python function).
    """
    cache = getattr(kernel, "_cache", None)
    return cache is not None and cache.__class__.__name__ != "NullCache"


def cache_dir(kernel) -> str | None:
    """Where numba keeps a kernel's compiled code (``None``: in memory, per process)."""
    return getattr(kernel._cache, "cache_path", None) if is_cached(kernel) else None
