"""Typed errors of pbpf_lab.

Every mistake a user can make (a bad file, a bad number, an impossible mission) raises a
subclass of :class:`InputError`, which is also a :class:`ValueError`, so library callers can
catch either. The command line turns any :class:`PbpfLabError` into one line on stderr and
exit code 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class PbpfLabError(Exception):
    """Base class of every error pbpf_lab raises on purpose."""


class InputError(PbpfLabError, ValueError):
    """An input (file, array, parameter) cannot be used as given."""


class ImageError(InputError):
    """An image file or array is missing, unreadable, empty, non-finite or too large."""


class TemplateError(InputError):
    """A template is unusable: larger than the image, without contrast, or malformed."""


class SettingsError(InputError):
    """A setting is out of its documented range (NaN, infinite, negative, ...)."""


class WorkspaceError(InputError):
    """Obstacles or workspace bounds are malformed (bad file, bad shape, bad numbers)."""


class MissionError(InputError):
    """A start or goal lies outside the workspace or inside an (inflated) obstacle."""


class CalibrationError(InputError):
    """A camera file, floor points or markers cannot be used, or a calibration cannot be
    made from the photos given (a board never found, too few usable photos).
    """


class UnknownMapError(InputError):
    """A bundled map name that does not exist."""


class CameraError(PbpfLabError, OSError):
    """No camera could be opened, or it delivered no frame."""


class OutputExistsError(PbpfLabError, FileExistsError):
    """An output folder exists and overwriting it was not asked for."""


class OutputError(PbpfLabError, OSError):
    """An output cannot be written where asked: the path runs through a file, its folder is
    not writable, or it names a folder that must not be replaced (the current one).
    """


class LimitError(PbpfLabError):
    """A student's function, run by a lab's experiment, ran past its time or memory limit
    (:mod:`pbpf_lab.course.limits`).
    """


class ServerError(PbpfLabError, OSError):
    """The 3D viewer's live server could not start, or stopped answering."""


class RobotError(PbpfLabError, OSError):
    """The robot could not be driven on: its port went away, a command was not acknowledged
    in time, it refused one, or a safety check stopped it.
    """
