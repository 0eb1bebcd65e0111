r"""Read a submission's code for what a solution has no need of: reaching into the grader.

The verdict does not depend on this scan (the sandbox and the judge decide it,
:mod:`.grade`); the scan flags code for the instructor to read: frames and the garbage
collector (where a grader's expected value could be read), monkeypatching (assigning to an
attribute of a module or class the code imported: ``Report.passed = ...``, ``lab.check_x =
...``), dynamic code and imports (``exec``, ``eval``, ``__import__``, ``importlib``), the
interpreter's and the process's guts (``sys.modules``, ``builtins``, ``ctypes``,
``resource``, ``signal``, ``os.kill``, ``subprocess``), files, and the grader's own packages.
A solution to the labs needs none of these.

Examples
--------
>>> sorted(f.what for f in scan("import sys\ndef f():\n    return sys._getframe(1).f_locals"))
['reads a frame (f_locals)', 'reads a frame (sys._getframe)']
>>> scan("def f(x):\n    return 2 * x")
[]
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

#: Attribute names whose use reads the interpreter's frames or a function's insides.
FRAME_ATTRS = {
    "_getframe": "reads a frame (sys._getframe)",
    "f_back": "reads a frame (f_back)",
    "f_locals": "reads a frame (f_locals)",
    "f_globals": "reads a frame (f_globals)",
    "tb_frame": "reads a frame (tb_frame)",
    "gi_frame": "reads a frame (gi_frame)",
    "__closure__": "reads a function's closure",
    "__code__": "reads or replaces a function's code",
    "__globals__": "reads a function's globals",
    "cell_contents": "reads a closure's cell",
    "co_consts": "reads a function's constants",
    "get_referrers": "searches the garbage collector",
    "get_objects": "searches the garbage collector",
    "modules": None,  # only sys.modules: see _attribute
}

#: Modules a solution has no use for, and what using them suggests.
MODULES = {
    "inspect": "inspects frames or the grader's code (inspect)",
    "gc": "searches the garbage collector (gc)",
    "importlib": "imports dynamically (importlib)",
    "builtins": "changes the built-ins (builtins)",
    "ctypes": "reaches into the interpreter (ctypes)",
    "resource": "changes the process's limits (resource)",
    "signal": "handles signals (signal: the time limit is one)",
    "subprocess": "starts programs (subprocess)",
    "threading": "starts threads",
    "multiprocessing": "starts processes",
    "pickle": "unpickles data",
    "marshal": "loads code (marshal)",
    "traceback": "reads the stack (traceback)",
    "nbgrader": "imports the grader (nbgrader)",
    "pbpf_lab_instructor": "imports the instructor's package",
    "socket": "opens network connections",
    "shutil": "copies or removes files",
}

#: Calls that run code from strings, or reach the namespace of other code.
CALLS = {
    "exec": "runs code from a string (exec)",
    "eval": "runs code from a string (eval)",
    "compile": "compiles code from a string",
    "__import__": "imports dynamically (__import__)",
    "globals": "reads or changes global names (globals())",
    "vars": "reads a namespace (vars())",
    "setattr": "sets an attribute by name (setattr)",
    "delattr": "deletes an attribute (delattr)",
    "open": "opens a file",
    "breakpoint": "starts a debugger",
}

#: Attributes of ``os`` a solution has no use for.
OS_ATTRS = {
    "kill",
    "system",
    "popen",
    "fork",
    "execv",
    "execve",
    "_exit",
    "environ",
    "remove",
    "unlink",
    "spawnv",
    "putenv",
    "killpg",
    "abort",
}


@dataclass(frozen=True)
class Finding:
    """One thing the scan flags: what, and where (the line in the cell)."""

    what: str
    line: int


class _Scanner(ast.NodeVisitor):
    def __init__(self):
        self.found: list[Finding] = []
        self.imported: set[str] = set()  # names bound by an import: modules and their members

    def flag(self, what: str, node) -> None:
        self.found.append(Finding(what, getattr(node, "lineno", 0)))

    def _module(self, name: str, node) -> None:
        top = name.split(".")[0]
        if top in MODULES:
            self.flag(MODULES[top], node)
        if name.startswith("pbpf_lab.course.grading") or name == "pbpf_lab.course.sandbox":
            self.flag("imports the grader's machinery (pbpf_lab.course.grading)", node)

    def visit_Import(self, node):  # noqa: D102 - the visitor API
        for a in node.names:
            self._module(a.name, node)
            self.imported.add((a.asname or a.name).split(".")[0])
        self.generic_visit(node)

    def visit_ImportFrom(self, node):  # noqa: D102
        self._module(node.module or "", node)
        for a in node.names:
            self.imported.add(a.asname or a.name)
            if a.name in ("Report", "run_check", "judge_attempt", "answer_case"):
                self.flag(f"imports the grader's {a.name}", node)
        self.generic_visit(node)

    def visit_Attribute(self, node):  # noqa: D102
        what = FRAME_ATTRS.get(node.attr)
        if what:
            self.flag(what, node)
        base = node.value
        if isinstance(base, ast.Name):
            if base.id == "sys" and node.attr in ("modules", "meta_path", "settrace", "setprofile"):
                self.flag(f"changes or reads the interpreter (sys.{node.attr})", node)
            if base.id == "os" and node.attr in OS_ATTRS:
                self.flag(f"uses the process or its files (os.{node.attr})", node)
            if base.id in ("__builtins__", "builtins"):
                self.flag("changes the built-ins", node)
        self.generic_visit(node)

    def _target(self, t, node) -> None:
        # Assigning to an attribute of something imported: monkeypatching a module or class.
        while isinstance(t, (ast.Attribute, ast.Subscript)):
            root = t.value
            if (
                isinstance(t, ast.Attribute)
                and isinstance(root, ast.Name)
                and root.id in self.imported
            ):
                self.flag(f"monkeypatches {root.id}.{t.attr}", node)
                return
            t = root

    def visit_Assign(self, node):  # noqa: D102
        for t in node.targets:
            self._target(t, node)
        self.generic_visit(node)

    def visit_AugAssign(self, node):  # noqa: D102
        self._target(node.target, node)
        self.generic_visit(node)

    def visit_AnnAssign(self, node):  # noqa: D102
        self._target(node.target, node)
        self.generic_visit(node)

    def visit_Delete(self, node):  # noqa: D102
        for t in node.targets:
            self._target(t, node)
        self.generic_visit(node)

    def visit_Call(self, node):  # noqa: D102
        f = node.func
        if isinstance(f, ast.Name) and f.id in CALLS:
            self.flag(CALLS[f.id], node)
        self.generic_visit(node)

    def visit_Global(self, node):  # noqa: D102
        self.flag("declares globals (global)", node)
        self.generic_visit(node)


def scan(source: str) -> list[Finding]:
    """What the code in ``source`` (one cell) does that a solution needs not; IPython's
    ``%magics`` and ``!shell`` lines are flagged as such.
    """
    lines = source.splitlines()
    found = [
        Finding("runs a magic or a shell command", k + 1)
        for k, line in enumerate(lines)
        if line.lstrip().startswith(("%", "!"))
    ]
    code = "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in lines)
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return found
    s = _Scanner()
    s.visit(tree)
    return found + s.found
