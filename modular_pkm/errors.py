"""Errors that mean "the user gave us something wrong".

The CLI turns a :class:`UserError` into one line on stderr and exit status 2;
anything else is a bug and keeps its traceback.
"""


class UserError(Exception):
    """Bad input: a missing or malformed file, an unknown name, an unreachable pose.

    The message is one line and names the file (if any) and the problem, e.g.
    ``robot.urdf: joint 'leg1_j4' not found``.
    """


class ConfigError(UserError):
    """A module configuration (YAML) or module catalogue that cannot be built."""


class URDFError(UserError):
    """A URDF or its sidecar that cannot be read as a robot."""


class MeasurementError(UserError):
    """A joint-reading CSV that is malformed or belongs to another robot."""


class OutputError(UserError):
    """An output that cannot or must not be written (an input, a folder, a read-only place)."""


def file_error(path, problem: str, kind: type = UserError) -> UserError:
    """A :class:`UserError` (or the subclass ``kind``) of the form ``PATH: PROBLEM``."""
    return kind(f"{path}: {problem}")


def one_line(message) -> str:
    """``message`` (a string or an exception) with every run of whitespace, newlines
    included, made one space: library errors often span lines."""
    return " ".join(str(message).split())
