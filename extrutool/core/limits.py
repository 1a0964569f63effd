"""How much an input may make extrutool allocate, checked before it allocates.

Assets come from anywhere; a 100-byte file can declare a 100,000 x 100,000 image, a data URI of
gigabytes or a billion triangles. Every reader compares what a file *declares* with these limits
(and with the file's real length) before decoding. The defaults fit ordinary assets (8K
textures, meshes of millions of triangles); the CLI's ``--max-*`` flags raise them, and library
callers use :func:`limits_in_effect`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass, replace

MIB = 1 << 20


@dataclass(frozen=True)
class Limits:
    image_pixels: int = 8192 * 8192  # width x height of one decoded image
    image_bytes: int = 1024 * MIB  # its decoded size (extrutool decodes to 32-bit floats)
    data_uri_bytes: int = 256 * MIB  # one base64 data URI, decoded
    triangles: int = 50_000_000  # of one asset, all primitives together
    file_bytes: int = 4096 * MIB  # one input file (a .glb, .gltf, or a buffer or image beside it)
    gltf_objects: int = 100_000  # JSON objects and arrays in one glTF (pygltflib takes ~0.25 ms each)
    # What trimesh may take to parse one OBJ, PLY or STL file, estimated from the file's own counts
    # (its text parser takes hundreds of bytes a line: 10 million OBJ faces peaked at 5 GB).
    mesh_parse_bytes: int = 4096 * MIB

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"limit {name} must be a positive integer, got {value!r}")


DEFAULT_LIMITS = Limits()


@dataclass(frozen=True)
class LimitOption:
    """A limit as users set it: ``--max-image-mb N`` on the command line, ``max_image_mb = N`` in a
    batch plan, counted in ``scale`` units of the :class:`Limits` field."""

    flag: str
    field: str
    scale: int
    help: str


#: Every limit users can set, in the order commands list them.
LIMIT_OPTIONS = (
    LimitOption("--max-image-pixels", "image_pixels", 1, "pixels of one decoded image (width x height)"),
    LimitOption("--max-image-mb", "image_bytes", MIB, "MiB of one decoded image (as 32-bit floats)"),
    LimitOption("--max-data-uri-mb", "data_uri_bytes", MIB, "MiB of one base64 data URI, decoded"),
    LimitOption("--max-triangles", "triangles", 1, "triangles of one asset"),
    LimitOption("--max-file-mb", "file_bytes", MIB, "MiB of one input file (an asset, or a buffer or image beside it)"),
    LimitOption("--max-gltf-objects", "gltf_objects", 1, "JSON objects and arrays of one glTF document"),
    LimitOption(
        "--max-mesh-parse-mb",
        "mesh_parse_bytes",
        MIB,
        "MiB trimesh may take to parse one OBJ, PLY or STL file, estimated from its own counts",
    ),
)
_current: ContextVar[Limits] = ContextVar("extrutool_limits", default=DEFAULT_LIMITS)


def current() -> Limits:
    """The limits readers apply now."""
    return _current.get()


@contextlib.contextmanager
def limits_in_effect(**changes: int) -> Iterator[Limits]:
    """Raise (or lower) limits for the block: ``with limits_in_effect(image_pixels=16384**2): ...``"""
    token = _current.set(replace(_current.get(), **changes))
    try:
        yield _current.get()
    finally:
        _current.reset(token)


def mebibytes(count: int) -> str:
    return f"{count / MIB:,.0f} MiB" if count >= MIB else f"{count:,} bytes"
