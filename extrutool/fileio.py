"""File plumbing shared by every command: checked inputs and atomic outputs.

An output is written to a temporary file in the destination folder and renamed over the target
only when complete, so a failure (or a kill) never leaves a truncated file, and an existing
output is replaced whole or not at all.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import InputError, UsageError


def readable_file(path: str | os.PathLike[str]) -> Path:
    """Return ``path`` as a Path after checking that it is a non-empty regular file."""
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", p)
    if not p.is_file():
        raise InputError("not a regular file", p)
    if not os.access(p, os.R_OK):
        raise InputError("file is not readable (permission denied)", p)
    if p.stat().st_size == 0:
        raise InputError("file is empty", p)
    return p


def check_output_path(path: str | os.PathLike[str], *inputs: str | os.PathLike[str]) -> Path:
    """Validate an output path before any work is done: its folder exists and it is no input."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError("output folder does not exist", p)
    if p.is_dir():
        raise UsageError("output path is a folder", p)
    if not os.access(parent, os.W_OK):
        raise UsageError("output folder is not writable", p)
    for source in inputs:
        src = Path(source)
        if src.exists() and p.exists() and os.path.samefile(src, p):
            raise UsageError("output would overwrite the input", p)
        if os.path.abspath(src) == os.path.abspath(p):
            raise UsageError("output would overwrite the input", p)
    return p


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` if the block succeeds.

    The temporary name keeps the target's suffix so that format-sniffing writers (OpenImageIO)
    pick the right format.
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=parent)
    except OSError as error:
        raise UsageError(f"cannot create a file in the output folder ({error.strerror})", target) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain open() would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(error, OSError) and error.filename in (str(tmp), tmp):
            raise OSError(error.errno, error.strerror, str(target)) from None  # name the user's file
        raise


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)
