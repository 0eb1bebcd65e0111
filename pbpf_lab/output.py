"""Files written whole or not at all, where they can be written, in strict JSON.

A file is written to a temporary sibling and moved into place with :func:`os.replace`, which
is atomic on one file system; a folder of results is staged the same way. An error or Ctrl-C
midway leaves the previous state untouched and no half-written output.

- **Where** (:func:`check_output_free`, :func:`check_output_file`): commands check their
  destination before any work, so ``--out /proc/x``, an output path through a file, or
  ``--out . --force`` (which would replace the folder the user stands in) fail at once, in
  one line, instead of after a minute of computing.
- **Leftovers**: temporary siblings are named ``.NAME.<pid>-<hex>.partial`` (``.old``,
  ``.tmp``). A process killed outright (SIGKILL) cannot remove its own: a staged folder is
  handed to a reaper process (:func:`pbpf_lab._child.remove_on_death`) that removes it when
  the process dies first, and the next write beside them removes any left whose process is
  gone.
- **JSON** (:func:`json_text`): strict, as every parser reads it: a non-finite number (an
  infinite clearance without obstacles, a NaN statistic) becomes ``null``.
- **What is replaced**: only a regular file the user may write (a link is written through
  to the regular file it names). A device, a FIFO, a folder or a read-only file is refused
  before any work (``--figure /dev/null`` as root would have replaced the device node), and
  checked again just before the commit. A new file or folder is moved into place only if
  nothing took its name meanwhile, and a folder replaced with ``force`` only if it is still
  the one that was checked: what appeared while the results were computed is never deleted.
- **Names** (:func:`printable`, :func:`one_line`): a file name that is not UTF-8 is shown
  with its odd bytes escaped, and control characters (a newline, a terminal's escape
  sequences) as escapes too, so a report or a terminal line about it never fails to encode,
  stays one line and cannot steer the terminal.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import secrets
import shutil
import stat
from collections.abc import Callable, Iterator
from pathlib import Path

from . import _child
from .errors import OutputError, OutputExistsError

#: The suffixes of temporary siblings (a staged folder, a replaced one, a file being written).
_SUFFIXES = (".partial", ".old", ".tmp")


# C0 and C1 controls, DEL, the Unicode line and paragraph separators and the bidirectional
# overrides (which reorder what a terminal shows).
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def one_line(text: str) -> str:
    r"""``text`` with its control characters shown as escapes (``\n``, ``\x1b``, ...): one
    line that cannot steer a terminal.

    Examples
    --------
    >>> one_line("a\nb\x1b[31m")
    'a\\nb\\x1b[31m'
    """
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


def printable(path: str | os.PathLike) -> str:
    r"""``path`` as one line of text that always encodes: bytes that are not UTF-8 shown as
    ``\xNN``, control characters escaped (:func:`one_line`).

    Examples
    --------
    >>> printable(b"map\xff.png".decode("utf-8", "surrogateescape"))
    'map\\xff.png'
    >>> printable("two\nlines.png")
    'two\\nlines.png'
    """
    return one_line(os.fsencode(path).decode("utf-8", "backslashreplace"))


def _finite(obj: object) -> object:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def json_text(obj: object, indent: int | None = 2) -> str:
    """``obj`` as strict JSON: ``NaN`` and ``Infinity`` (which JSON does not have) become
    ``null``.

    Examples
    --------
    >>> json_text({"clearance_m": float("inf"), "n": [1.5, float("nan")]}, indent=None)
    '{"clearance_m": null, "n": [1.5, null]}'
    """
    return json.dumps(_finite(obj), indent=indent, allow_nan=False)


def _sibling(path: Path, suffix: str) -> Path:
    return path.parent / f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}{suffix}"


def _alive(pid: int) -> bool:
    if os.name != "posix":
        return True  # no harmless liveness test (os.kill would end the process): keep it
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists, owned by someone else
    return True


def remove_stale_siblings(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary siblings of ``path`` left by processes that no longer run (a
    run killed with SIGKILL); return what was removed.
    """
    path = Path(path)
    pattern = re.compile(
        re.escape(f".{path.name}.")
        + r"(\d+)-[0-9a-f]{12}("
        + "|".join(re.escape(x) for x in _SUFFIXES)
        + ")$"
    )
    removed: list[Path] = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for e in entries:
        m = pattern.match(e.name)
        if not m or _alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError):
            if e.is_dir(follow_symlinks=False):
                shutil.rmtree(e.path)
            else:
                os.unlink(e.path)
            removed.append(Path(e.path))
    return removed


def _remove(path: Path) -> None:
    # A folder is removed with its contents; a file or a link (even one to a folder) alone.
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


def _target_file(path: Path) -> tuple[Path, os.stat_result | None]:
    # The file a write to ``path`` replaces (a link's target) and what it is now (None:
    # absent), or OutputError unless it is a regular file the user may write, or absent.
    shown = printable(path)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    try:
        st = os.lstat(target)
    except (FileNotFoundError, NotADirectoryError):  # a path through a file: said later
        if target is not path:
            raise OutputError(f"cannot write {shown}: it is a link to nothing") from None
        return target, None
    except OSError as exc:
        raise OutputError(f"cannot write {shown}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"cannot write {shown}: it is a folder")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"cannot write {shown}: it is not a regular file (a device, a FIFO, a "
            "socket); not replaced"
        )
    if not st.st_mode & 0o222 or not os.access(target, os.W_OK):  # root may write a 0444 file
        raise OutputError(f"cannot write {shown}: it is read-only; not replaced")
    return target, st


def _same(a: os.stat_result | None, b: os.stat_result | None) -> bool:
    # The same file, untouched: its inode (which a new file may reuse), its kind, and its
    # change time (a folder's changes when anything is added to it).
    def key(st: os.stat_result) -> tuple:
        return (st.st_dev, st.st_ino, stat.S_IFMT(st.st_mode), st.st_ctime_ns, st.st_mtime_ns)

    if a is None or b is None:
        return a is b
    return key(a) == key(b)


def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None


def _commit_file(tmp: Path, target: Path, checked: os.stat_result | None, shown: str) -> None:
    # Move tmp onto target if target is still what was checked: absent (a hard link fails if
    # the name was taken meanwhile) or the same regular file.
    if checked is None:
        try:
            os.link(tmp, target)
        except FileExistsError:
            raise OutputError(
                f"cannot write {shown}: it appeared while it was written; not replaced"
            ) from None
        except OSError:  # no hard links here (FAT, some network mounts): check, then move
            if os.path.lexists(target):
                raise OutputError(
                    f"cannot write {shown}: it appeared while it was written; not replaced"
                ) from None
            os.replace(tmp, target)
        else:
            os.unlink(tmp)
        return
    if not _same(_lstat(target), checked):
        raise OutputError(
            f"cannot write {shown}: it was replaced while it was written; not replaced"
        )
    os.replace(tmp, target)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    ``path`` must be absent or a regular file the user may write (a link is written through
    to its target); the file gets the usual permissions (0666 less the umask), like any file
    the user writes.

    Raises
    ------
    OutputError
        ``path`` is a folder, a device, a FIFO, a read-only file or a link to nothing; it
        changed while it was written; or the write failed (a full disk).
    """
    path = Path(path)
    shown = printable(path)
    target, checked = _target_file(path)
    remove_stale_siblings(target)
    tmp = _sibling(target, ".tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        _commit_file(tmp, target, checked, shown)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(f"cannot write {shown}: {exc.strerror or exc}") from None
        raise
    return path


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, obj: object) -> Path:
    """Write ``obj`` as indented strict JSON (:func:`json_text`) to ``path`` atomically."""
    return write_text(path, json_text(obj) + "\n")


def _existing_ancestor(path: Path) -> tuple[Path, list[Path]]:
    # The nearest ancestor of path that exists, and the folders below it still to be made.
    missing = []
    p = path
    while not os.path.lexists(p):
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    return p, missing[::-1]


def _check_writable_in(folder: Path, target: Path) -> None:
    shown = printable(target)
    if not folder.is_dir():
        raise OutputError(f"cannot write {shown}: {printable(folder)} is not a folder")
    probe = _sibling(folder / target.name, ".tmp")
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise OutputError(
            f"cannot write {shown}: {printable(folder)} is not writable ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(probe)
    _check_room(folder, shown)


#: Room an output needs, bytes: a report's figures and pages take a few MB. Checked before
#: the work, so a full disk or a small file-size limit (``ulimit -f``) is said at once, not
#: after a minute of computing (a write that fails anyway is still an OutputError).
MIN_FREE_BYTES = 64 << 20
MIN_FILE_BYTES = 16 << 20


def _check_room(folder: Path, shown: str) -> None:
    free = limit = None
    with contextlib.suppress(OSError, AttributeError, ValueError):
        st = os.statvfs(folder)
        free = st.f_bavail * st.f_frsize
    with contextlib.suppress(ImportError, OSError, ValueError):
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        limit = None if soft == resource.RLIM_INFINITY else soft
    if free is not None and free < MIN_FREE_BYTES:
        raise OutputError(
            f"cannot write {shown}: its disk has {free >> 20} MB free, under the "
            f"{MIN_FREE_BYTES >> 20} MB an output may need"
        )
    if limit is not None and limit < MIN_FILE_BYTES:
        raise OutputError(
            f"cannot write {shown}: files are limited to {limit >> 10} kB here (ulimit -f), "
            f"under the {MIN_FILE_BYTES >> 20} MB an output may need"
        )


def check_output_free(path: str | os.PathLike, force: bool = False) -> None:
    """Check, before any work, that a results folder can be written at ``path``.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.
    OutputError
        ``path`` exists but is not a folder; it is the current folder, one above it, the
        home folder or a file-system root (``--out . --force`` would replace the work it
        stands in); the path runs through a file; or its folder is not writable (``/proc``,
        ``/sys``, a read-only mount).
    """
    p = Path(path)
    shown = printable(p)
    if os.path.lexists(p):
        if not force:
            raise OutputExistsError(f"output folder {shown} exists; pass --force to replace it")
        if not p.is_dir():  # follows a symlink: one to a folder is a folder
            raise OutputError(f"output {shown} exists and is not a folder; not replaced")
        real, here = p.resolve(), Path.cwd().resolve()
        home = Path(os.path.expanduser("~")).resolve()
        if real in (here, home) or real in here.parents or real.parent == real:
            raise OutputError(
                f"refusing to replace {shown}: it is the current folder, one "
                "above it, the home folder or a root"
            )
    ancestor, _ = _existing_ancestor(p.parent)
    _check_writable_in(ancestor, p)


def check_output_file(path: str | os.PathLike) -> None:
    """Check, before any work, that a file can be written (replaced) at ``path``: its folder
    exists and is writable, and ``path`` is absent or a regular file the user may write (a
    link: its target is), never a folder, a device or a FIFO.

    Raises
    ------
    OutputError
    """
    p = Path(path)
    target, _ = _target_file(p)
    if not os.path.lexists(target.parent):
        raise OutputError(
            f"cannot write {printable(p)}: folder {printable(target.parent)} does not exist"
        )
    _check_writable_in(target.parent, p)


@contextlib.contextmanager
def staged_directory(
    path: str | Path, force: bool = False, before_commit: Callable[[], None] | None = None
) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success it becomes ``path``.

    On any exception (KeyboardInterrupt included) the temporary folder is removed, and so
    are the parent folders made for it, and ``path`` is left as it was. ``before_commit()``
    is called last before the folder moves into place (a command passes a check for a
    pending Ctrl-C there).

    Raises
    ------
    OutputExistsError, OutputError
        See :func:`check_output_free`.
    """
    path = Path(path)
    check_output_free(path, force)
    checked = _lstat(path)
    _, made = _existing_ancestor(path.parent)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write {printable(path)}: {exc.strerror or exc}") from None
    remove_stale_siblings(path)
    tmp = _sibling(path, ".partial")
    for folder in made:  # a SIGKILL now: removed by the reaper, if still empty
        _child.remove_on_death(folder, only_if_empty=True)
    _child.remove_on_death(tmp)
    try:
        tmp.mkdir()  # 0777 less the umask, like any folder the user makes
        yield tmp
        if before_commit is not None:
            before_commit()
        _commit_folder(tmp, path, checked)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        for folder in reversed(made):  # deepest first; only if still empty
            with contextlib.suppress(OSError):
                folder.rmdir()
        if isinstance(exc, OSError) and not isinstance(exc, (OutputError, OutputExistsError)):
            raise OutputError(f"cannot write {printable(path)}: {exc.strerror or exc}") from None
        raise
    finally:
        for p in (tmp, *made):
            _child.forget(p)


def _commit_folder(tmp: Path, path: Path, checked: os.stat_result | None) -> None:
    # Move the staged folder onto path if path is still what was checked: absent, or (with
    # force) the very folder or link checked, which is then removed. What took the name
    # meanwhile is left alone: a rename onto a folder that holds anything fails.
    shown = printable(path)
    if checked is None:
        try:
            os.rename(tmp, path)
        except OSError:
            if not os.path.lexists(path):
                raise
            raise OutputExistsError(
                f"output folder {shown} appeared while the results were computed; not replaced"
            ) from None
        return
    if not _same(_lstat(path), checked):
        raise OutputExistsError(
            f"output folder {shown} was replaced while the results were computed; not replaced"
        )
    old = _sibling(path, ".old")
    os.replace(path, old)
    os.replace(tmp, path)
    _remove(old)
