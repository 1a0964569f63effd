"""The two kinds of failure a user can cause, the one kind they cannot, and how the CLI reports them.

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


class InternalError(ExtrutoolError):
    """A failure that is not about the input (exit status 3): a module that will not import, an
    AttributeError inside a dependency, a bug. Readers that turn a dependency's exceptions into
    refusals raise this for the ones no input can cause, so a broken install or a crash inside
    trimesh is never reported as a malformed file, and fuzz tests count it as a failure."""

    exit_status = 3

    def __str__(self) -> str:
        where = f" while reading {self.path}" if self.path else ""
        return f"internal error{where}: {self.message} (a bug or a broken install, not a problem with the input)"


#: Exceptions that no input file can cause: raised inside a reader, they mean a bug or a broken
#: install. (TypeError, ValueError, KeyError, IndexError and the like can be the input's doing.)
NOT_INPUT_EXCEPTIONS: tuple[type[BaseException], ...] = (
    ImportError,
    AttributeError,
    NameError,
    AssertionError,
    NotImplementedError,
    SystemError,
)


def refusal_or_internal(error: BaseException, message: str, path: str | PathLike[str] | None) -> ExtrutoolError:
    """The error to raise for a dependency's exception while reading ``path``: an
    :class:`InputError` with ``message`` when the input can have caused it, else an
    :class:`InternalError` naming the exception. A MemoryError is raised again as it is."""
    if isinstance(error, MemoryError):  # the machine's limit, not the file's fault: the CLI says so
        raise error
    if isinstance(error, NOT_INPUT_EXCEPTIONS):
        detail = str(error).strip().splitlines()[0] if str(error).strip() else ""
        return InternalError(f"{type(error).__name__}{': ' + detail[:200] if detail else ''}", path)
    return InputError(message, path)


class ExtrutoolWarning(UserWarning):
    """Something works but is probably not what the user meant (e.g. a shape that fills the map)."""
