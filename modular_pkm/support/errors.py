"""Errors that mean "the user gave us something wrong".

The CLI turns a :class:`UserError` into one line on stderr and exit status 2;
anything else is a bug and keeps its traceback.
"""


class UserError(Exception):
    """Bad input: a missing or malformed file, an unknown name, an unreachable pose.

    The message is one line and names the file (if any) and the problem, e.g.
    ``robot.urdf: joint 'leg1_j4' not found``.
    """

    @classmethod
    def at(cls, path: object, problem: str) -> "UserError":
        """The error ``PATH: PROBLEM`` of this kind (the one way every layer names a file's problem).

        >>> URDFError.at("robot.urdf", "joint 'leg1_j4' not found")
        URDFError("robot.urdf: joint 'leg1_j4' not found")
        """
        return cls(f"{path}: {problem}")


class ConfigError(UserError):
    """A module configuration (YAML) or module catalogue that cannot be built."""


class URDFError(UserError):
    """A URDF or its sidecar that cannot be read as a robot."""


class MeasurementError(UserError):
    """A joint-reading CSV that is malformed or belongs to another robot."""


class OutputError(UserError):
    """An output that cannot or must not be written (an input, a folder, a read-only place)."""


def one_line(message: object) -> str:
    """``message`` (a string or an exception) with every run of whitespace, newlines
    included, made one space: library errors often span lines.

    >>> one_line(ValueError("line 1\\n   line 2"))
    'line 1 line 2'
    """
    return " ".join(str(message).split())
