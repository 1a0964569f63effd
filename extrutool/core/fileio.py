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

from extrutool.core import limits
from extrutool.core.errors import InputError, UsageError

#: The suffixes of glTF files (binary and JSON).
GLTF_FILE_SUFFIXES = (".glb", ".gltf")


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
    check_file_size(p, p)
    return p


def check_file_size(path: Path, origin: str | os.PathLike[str], what: str = "file") -> None:
    """Refuse a file larger than the limit (:mod:`extrutool.core.limits`) before reading it."""
    size, allowed = path.stat().st_size, limits.current().file_bytes
    if size > allowed:
        raise InputError(
            f"{what} is {limits.mebibytes(size)}, over the limit of {limits.mebibytes(allowed)} "
            "(raise it with --max-file-mb)",
            origin,
        )


#: What a file holds, by its first bytes, for naming a mis-named input.
_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"v/1\x01", "an OpenEXR image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"glTF", "a binary glTF asset (.glb)"),
    (b"PK\x03\x04", "a zip archive"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"%PDF", "a PDF document"),
)


def content_kind(path: str | os.PathLike[str]) -> str | None:
    """What the file's first bytes say it is ("a PNG image"...), or None when they say nothing."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(16)
    except OSError:
        return None
    return next((kind for magic, kind in _MAGIC if head.startswith(magic)), None)


def misnamed(path: str | os.PathLike[str], expected: tuple[str, ...]) -> str:
    """`` (the file holds a PNG image)`` when its content is a known kind other than ``expected``
    (kinds as :func:`content_kind` names them), else an empty string."""
    kind = content_kind(path)
    return f" (the file holds {kind})" if kind is not None and kind not in expected else ""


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


def output_folder(path: str | os.PathLike[str], what: str) -> Path:
    """``path`` as a folder to write into, created if need be; a file there, or a folder that
    cannot be made, is a usage error naming it."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{what} output must be a folder", folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"cannot create the output folder ({error.strerror})", folder) from None
    return folder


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
