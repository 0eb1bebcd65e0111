"""Work out the shown cases' expected values and store them in the student package.

``python -m pbpf_lab_instructor.shown`` writes ``pbpf_lab/course/data/shown.npz`` (the
file the student's checks read; commit it with the change that made it);
``python -m pbpf_lab_instructor.shown --check`` says whether it is current (a test runs it).
"""

from __future__ import annotations

import io
import sys

import numpy as np

from pbpf_lab.course import SHOWN_PATH

from .labs import LABS
from .labs._values import storable


def compute() -> dict[str, np.ndarray]:
    """Every lab's shown values, as stored."""
    out: dict[str, np.ndarray] = {}
    for lab in LABS:
        for k, v in lab.shown_values().items():
            out[k] = storable(v)
    return dict(sorted(out.items()))


def differences(stored: dict, computed: dict) -> list[str]:
    """The keys whose stored value is missing, extra or not what the references give now."""
    out = sorted(set(stored) ^ set(computed))
    for k in sorted(set(stored) & set(computed)):
        a, b = _comparable(stored[k]), _comparable(computed[k])
        if a.dtype.kind == "U" or b.dtype.kind == "U":
            if str(a) != str(b):
                out.append(k)
            continue
        tol = 1e-6 if a.dtype.kind == "f" else 0
        if a.shape != b.shape or not np.allclose(a, b, atol=tol, rtol=1e-6, equal_nan=True):
            out.append(k)
    return out


def _comparable(value) -> np.ndarray:
    a = np.asarray(value) if isinstance(value, np.ndarray) else storable(value)
    return a


def write(path=SHOWN_PATH) -> None:
    """Store :func:`compute`'s values at ``path`` (whole or not at all)."""
    from pbpf_lab.output import write_bytes

    buf = io.BytesIO()
    np.savez_compressed(buf, **compute())
    write_bytes(path, buf.getvalue())


def main(argv=None) -> int:
    """``python -m pbpf_lab_instructor.shown [--check]``."""
    args = sys.argv[1:] if argv is None else argv
    if args == ["--check"]:
        with np.load(SHOWN_PATH) as f:
            stored = {k: f[k] for k in f.files}
        bad = differences(stored, compute())
        if bad:
            print(f"{SHOWN_PATH} is stale: {', '.join(bad[:8])}", file=sys.stderr)
            return 1
        print(f"{SHOWN_PATH} is current")
        return 0
    if args:
        print("usage: python -m pbpf_lab_instructor.shown [--check]", file=sys.stderr)
        return 2
    write()
    print(f"wrote {SHOWN_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
