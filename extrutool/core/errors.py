"""The two kinds of failure a user can cause, and how the CLI reports them.

Every error names the file it is about, so the CLI can print one line such as
``extrutool: error: crate.obj: mesh has no TEXCOORD_0`` and exit with the right status.
"""

from __future__ import annotations

from os import PathLike


class ExtrutoolError(Exception):
    """Base class: a problem the user can fix, reported without a traceback."""

    exit_status = 1

    def __init__(self, message: str, path: str | PathLike[str] | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = None if path is None else str(path)

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class InputError(ExtrutoolError):
    """An input file is missing, unreadable or not what it claims to be (exit status 1)."""

    exit_status = 1


class UsageError(ExtrutoolError):
    """A flag or path given on the command line is invalid (exit status 2)."""

    exit_status = 2


class ExtrutoolWarning(UserWarning):
    """Something works but is probably not what the user meant (e.g. a shape that fills the map)."""
