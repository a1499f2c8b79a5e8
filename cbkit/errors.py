"""The cbkit error family.

Every error cbkit raises on purpose derives from :class:`CBKitError`, so a caller
(and the CLI) can catch the whole family with one ``except`` clause. Messages name
the culprit: the file, the joint (1-based) and the key.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "CBKitError",
    "RobotFileError",
    "RobotNotFoundError",
    "ModelError",
    "InputError",
    "URDFExportError",
    "URDFImportError",
    "DHTableError",
    "EngineError",
    "CBKitWarning",
]


class CBKitError(Exception):
    """Base class of every error cbkit raises on purpose."""

    def one_line(self) -> str:
        """The message on one line (what the CLI prints)."""
        return " ".join(str(self).split())


class ModelError(CBKitError, ValueError):
    """A robot description that is not valid (bad parameter, inconsistent joint).

    Attributes
    ----------
    problems : tuple of (key, message)
        Every problem found, each naming the key at fault.
    """

    def __init__(self, message: str, problems: Sequence[tuple[str, str]] = ()):
        super().__init__(message)
        self.problems = tuple(problems)


class RobotFileError(CBKitError, ValueError):
    """One or more problems in a robot file, all reported together.

    Parameters
    ----------
    path : str
        The file (or a label such as ``"<string>"``) the problems were found in.
    problems : sequence of str
        One message a problem, each already naming the joint and the key.
    """

    def __init__(self, path: str, problems: Sequence[str]):
        self.path = str(path)
        self.problems = tuple(problems)
        if len(self.problems) == 1:
            text = f"{self.path}: {self.problems[0]}"
        else:
            lines = "\n".join(f"  - {p}" for p in self.problems)
            text = f"{self.path}: {len(self.problems)} problems:\n{lines}"
        super().__init__(text)

    def one_line(self) -> str:
        return f"{self.path}: " + "; ".join(self.problems)


class RobotNotFoundError(CBKitError, LookupError):
    """A robot name that is neither a bundled robot nor an existing file."""


class InputError(CBKitError, ValueError):
    """Numeric input of the wrong shape or with non-finite values."""


class URDFExportError(CBKitError):
    """A robot that cannot be written as URDF."""


class URDFImportError(CBKitError, ValueError):
    """A URDF that cannot be read as a serial C-B arm; the message names the file and the
    joint or link at fault."""


class DHTableError(CBKitError, ValueError):
    """A Denavit-Hartenberg table with problems; the message names the file, row and column."""


class EngineError(CBKitError, ValueError):
    """A URDF a reference engine cannot load or answer for, or an engine that is not
    installed; the message names the engine, the file and the joint or link."""


class CBKitWarning(UserWarning):
    """Something cbkit accepted but a user should know: it names the file and the link."""
