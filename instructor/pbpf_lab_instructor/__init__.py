"""pbpf_lab's course, the instructor's side (not for students).

- ``notebooks/``: the labs as the instructor has them, with the solutions and the model
  answers (``nbgrader generate_assignment`` makes the student versions;
  :mod:`.release` makes the same ones for the student package);
- :mod:`.labs`: per lab, the reference answers, the answers of the mistakes the cases name,
  and the hidden cases; :mod:`.shown` stores the shown cases' values in the student package;
- :mod:`.graders`: which check cell grades which function with which cases;
- :mod:`.judge` and :mod:`.grade`: the solution cells run in a sandbox process, the answers
  judged in the autograder's;
- :mod:`.scan`: code in a submission that reaches into the grader, flagged;
- :mod:`.nbgrader`: the preprocessors that put all this into ``nbgrader autograde``
  (``configure(c)`` in the course's ``nbgrader_config.py``).

The repository's ``docs/course.md`` says how to install and configure it, and what is and is
not protected.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__version__ = "0.1.0"


def notebooks_dir() -> Path:
    """The folder of the instructor's notebooks (copy them into a course's ``source/``).

    Examples
    --------
    >>> sorted(p.name for p in notebooks_dir().glob("*.ipynb"))[0]
    '02_lab_vision.ipynb'
    """
    return Path(str(files("pbpf_lab_instructor") / "notebooks"))
