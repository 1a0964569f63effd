"""Image files in and out, through OpenImageIO.

Extrusion maps are data, not pictures: alpha is the shape, never a coverage to premultiply by,
and no colour transform may touch any channel. OpenImageIO associates alpha by default, which
would destroy R, G and B wherever A is 0, so every read and write here says otherwise.

OpenImageIO is imported by the functions that decode or encode, not by this module: commands
read :data:`MAX_IMAGE_SIDE` and the :class:`Image` type from here without touching a file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from extrutool.core import limits
from extrutool.core.errors import InputError
from extrutool.core.fileio import atomic_output, misnamed, readable_file

if TYPE_CHECKING:
    import OpenImageIO as oiio

#: Largest side of an image read or rendered, and largest pixel count read: a guard against files
#: whose header declares a size that would exhaust memory when decoded.
MAX_IMAGE_SIDE = 16384


@dataclass(frozen=True)
class Image:
    """Decoded pixels (H x W x C, float32; [0, 1] for integer formats) and string metadata."""

    pixels: np.ndarray
    metadata: dict[str, str] = field(default_factory=dict)
    bits: int = 8

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.pixels.shape[1], self.pixels.shape[0]


def _data_spec_config() -> oiio.ImageSpec:
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    return config


@contextlib.contextmanager
def _decoder_chatter() -> Iterator[list[str]]:
    """Collect what C decoders (libpng, libjpeg, ...) print straight to fd 2 during the block.

    Their lines would otherwise break the one-line error contract; the list is filled on exit.
    """
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(line for line in sink.read().decode("utf-8", "replace").splitlines() if line.strip())


def check_image_size(width: int, height: int, channels: int, origin: str | os.PathLike[str]) -> None:
    """Refuse an image whose header declares more than the limits allow, before decoding it."""
    allowed = limits.current()
    if width * height > allowed.image_pixels:
        raise InputError(
            f"image is {width}x{height} ({width * height:,} pixels), over the limit of {allowed.image_pixels:,} "
            "(raise it with --max-image-pixels)",
            origin,
        )
    decoded = width * height * max(channels, 1) * 4  # decoded as 32-bit floats
    if decoded > allowed.image_bytes:
        raise InputError(
            f"image is {width}x{height}x{channels}: {limits.mebibytes(decoded)} decoded, over the limit of "
            f"{limits.mebibytes(allowed.image_bytes)} (raise it with --max-image-mb)",
            origin,
        )


def read_image(path: str | os.PathLike[str]) -> Image:
    """Read any image OpenImageIO knows (PNG, JPEG, TIFF, EXR, ...), 1 to 4 channels."""
    p = readable_file(path)
    with _decoder_chatter() as chatter:
        try:
            return _decode(p)
        except InputError as error:
            problem = error
    detail = f" ({chatter[0].strip()[:160]})" if chatter and "(" not in problem.message else ""
    raise InputError(problem.message + detail, p)


def _decode(p: Path) -> Image:
    import OpenImageIO as oiio

    image_input = oiio.ImageInput.open(str(p), _data_spec_config())
    if image_input is None:
        detail = oiio.geterror().strip().splitlines()
        reason = detail[0] if detail else "unknown format"
        kind = misnamed(p, ("a PNG image", "a JPEG image", "an OpenEXR image", "a TIFF image"))
        raise InputError(f"not a readable image{kind or f' ({reason})'}", p)
    try:
        spec = image_input.spec()
        if spec.width <= 0 or spec.height <= 0:
            raise InputError(f"image has no pixels ({spec.width}x{spec.height})", p)
        check_image_size(spec.width, spec.height, spec.nchannels, p)
        if not 1 <= spec.nchannels <= 4:
            raise InputError(f"image has {spec.nchannels} channels; extrutool reads images of 1 to 4", p)
        pixels = image_input.read_image(0, 0, 0, spec.nchannels, "float")
        if pixels is None:
            raise InputError(f"image data is corrupt ({oiio.geterror().strip() or 'read failed'})", p)
        metadata = {attr.name: str(attr.value) for attr in spec.extra_attribs}
        bits = int(spec.get_int_attribute("oiio:BitsPerSample", 0)) or spec.format.size() * 8
    finally:
        image_input.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    return Image(pixels=pixels, metadata=metadata, bits=bits)


def encode_image(pixels: np.ndarray, path: str | os.PathLike[str], metadata: dict[str, str] | None = None) -> None:
    """Write ``pixels`` (H x W x C, uint8, uint16 or float32) to ``path`` as-is (not atomic)."""
    import OpenImageIO as oiio

    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    height, width, channels = pixels.shape
    formats = {np.dtype(np.uint8): oiio.UINT8, np.dtype(np.uint16): oiio.UINT16, np.dtype(np.float32): oiio.FLOAT}
    fmt = formats.get(pixels.dtype)
    if fmt is None:
        raise TypeError(f"unsupported pixel type {pixels.dtype}")
    spec = oiio.ImageSpec(width, height, channels, fmt)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    # "Raw" keeps OpenImageIO from tagging the file sRGB (sRGB/gAMA/cHRM chunks): it is data.
    spec.attribute("oiio:ColorSpace", "Raw")
    # No time stamp (TIFF's DateTime, EXR's capDate): the same pixels give the same bytes.
    spec.attribute("DateTime", "")
    for key, value in (metadata or {}).items():
        spec.attribute(key, str(value))
    image_output = oiio.ImageOutput.create(str(path))
    if image_output is None:
        raise OSError(errno.EIO, f"no image writer for this file type ({oiio.geterror().strip()})", str(path))
    try:
        if not image_output.open(str(path), spec) or not image_output.write_image(np.ascontiguousarray(pixels)):
            raise OSError(errno.EIO, image_output.geterror() or oiio.geterror() or "write failed", str(path))
    finally:
        image_output.close()


def write_image(pixels: np.ndarray, path: str | os.PathLike[str], metadata: dict[str, str] | None = None) -> Path:
    """Write ``pixels`` to ``path`` atomically (temporary file, then rename)."""
    with atomic_output(path) as tmp:
        encode_image(pixels, tmp, metadata)
    return Path(path)


def check_image_header(path: str | os.PathLike[str], origin: str | os.PathLike[str], what: str) -> None:
    """Read only an image file's header: refuse it if it cannot be read or declares more than
    the limits allow (for commands that carry images, or hand them to other decoders)."""
    import OpenImageIO as oiio

    with _decoder_chatter() as chatter:
        image_input = oiio.ImageInput.open(str(path), _data_spec_config())
        if image_input is None:
            reason = (oiio.geterror().strip().splitlines() or chatter or ["unknown format"])[0]
            raise InputError(f"{what}: not a readable image ({reason.strip()[:160]})", origin)
        try:
            spec = image_input.spec()
            check_image_size(spec.width, spec.height, spec.nchannels, origin)
        except InputError as error:
            raise InputError(f"{what}: {error.message}", origin) from None
        finally:
            image_input.close()


#: The image formats a glTF may hold (the core's PNG and JPEG; WebP and KTX2 through
#: extensions), by their first bytes: MIME type, and the suffix OpenImageIO decodes them by.
_IMAGE_SIGNATURES = (
    (b"\x89PNG\r\n\x1a\n", "image/png", ".png"),
    (b"\xff\xd8\xff", "image/jpeg", ".jpg"),
    (b"\xabKTX 20\xbb\r\n\x1a\n", "image/ktx2", ".ktx2"),
)
CORE_IMAGE_TYPES = ("image/png", "image/jpeg")


def image_mime(data: bytes) -> str | None:
    """The MIME type of an encoded image from its first bytes (PNG, JPEG, WebP, KTX2), or None."""
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return next((mime for magic, mime, _ in _IMAGE_SIGNATURES if data.startswith(magic)), None)


def image_dimensions(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's or WebP's header, without decoding it; None for other data
    or a header too short to say."""
    mime = image_mime(data)
    if mime == "image/png" and len(data) >= 24 and data[12:16] == b"IHDR":
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if mime != "image/webp" or len(data) < 30:
        return None
    chunk = data[12:16]
    if chunk == b"VP8 " and data[23:26] == b"\x9d\x01\x2a":  # lossy: 14-bit sizes after the start code
        return int.from_bytes(data[26:28], "little") & 0x3FFF, int.from_bytes(data[28:30], "little") & 0x3FFF
    if chunk == b"VP8L" and data[20] == 0x2F:  # lossless: 14-bit sizes minus one, packed
        bits = int.from_bytes(data[21:25], "little")
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    if chunk == b"VP8X":  # extended: 24-bit canvas sizes minus one
        return int.from_bytes(data[24:27], "little") + 1, int.from_bytes(data[27:30], "little") + 1
    return None


def image_suffix(data: bytes) -> str:
    """The file suffix OpenImageIO decodes ``data`` by (its format's; JPEG's when unknown, which
    then fails as a damaged JPEG would)."""
    mime = image_mime(data)
    if mime == "image/webp":
        return ".webp"
    return next((suffix for _, known, suffix in _IMAGE_SIGNATURES if known == mime), ".jpg")


def check_image_bytes(data: bytes, origin: str | os.PathLike[str], what: str) -> None:
    """:func:`check_image_header` for an image held in memory (a glTF's embedded image)."""
    suffix = image_suffix(data)
    with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
        tmp = Path(folder) / f"embedded{suffix}"
        tmp.write_bytes(data)
        check_image_header(tmp, origin, what)


def decode_image_bytes(data: bytes, suffix: str, origin: str | os.PathLike[str]) -> Image:
    """Decode an image held in memory (a glTF buffer view); ``origin`` names it in errors."""
    with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
        tmp = Path(folder) / f"embedded{suffix}"
        tmp.write_bytes(data)
        try:
            return read_image(tmp)
        except InputError as error:
            raise InputError(f"embedded image: {error.message}", origin) from None
