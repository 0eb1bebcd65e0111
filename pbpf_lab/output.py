"""Files written whole or not at all.

A file is written to a temporary sibling and moved into place with :func:`os.replace`, which
is atomic on one file system; a folder of results is staged the same way. An error or Ctrl-C
midway leaves the previous state untouched and no half-written output.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
from pathlib import Path
from typing import Iterator

from .errors import OutputExistsError


def _sibling(path: Path, suffix: str) -> Path:
    return path.parent / f".{path.name}.{secrets.token_hex(6)}{suffix}"


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    The file gets the usual permissions (0666 less the umask), like any file the user writes.
    """
    path = Path(path)
    tmp = _sibling(path, ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj: object) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically; return the path."""
    return write_text(path, json.dumps(obj, indent=2) + "\n")


def check_output_free(path: str | Path, force: bool = False) -> None:
    """Raise :class:`OutputExistsError` if ``path`` exists and ``force`` is false.

    Commands call it before long work, so a taken folder is refused at once."""
    if Path(path).exists() and not force:
        raise OutputExistsError(f"output folder {path} exists; pass --force to replace it")


@contextlib.contextmanager
def staged_directory(path: str | Path, force: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it becomes ``path``.

    On any exception (KeyboardInterrupt included) the temporary folder is removed and
    ``path`` is left as it was.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is false.
    """
    path = Path(path)
    check_output_free(path, force)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(path, ".partial")
    tmp.mkdir()  # 0777 less the umask, like any folder the user makes
    try:
        yield tmp
        if path.exists():
            old = _sibling(path, ".old")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
