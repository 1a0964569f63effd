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
import struct
import sys
import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from extrutool.core import limits, memo
from extrutool.core.errors import InputError
from extrutool.core.fileio import atomic_output, misnamed, readable_file
from extrutool.core.memo import clear_caches as clear_caches  # beside the encoding the memo serves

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


#: How far a PNG's image data may inflate beyond what its header declares. libpng inflates a
#: stream to its end, discarding what the image does not need, at seconds per megabyte of a
#: bomb's file; the stream is inflated here first, in bounded pieces, and refused as soon as it
#: passes the declared size by more than this.
PNG_INFLATE_SLACK = 1 << 20
#: Most scans a JPEG may have: each scan of a progressive JPEG makes libjpeg pass over the whole
#: image again (libjpeg-turbo suggests this limit), so thousands of tiny scans cost minutes.
MAX_JPEG_SCANS = 500
#: Most chunks a PNG may have (an encoder's IDAT chunks hold 8 KiB or more: a 16384² RGBA image
#: needs some 130,000 of them).
MAX_PNG_CHUNKS = 1_000_000
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}  # by colour type: grey, RGB, palette, grey+alpha, RGBA
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2))
_PIECE = 1 << 20


def png_data_size(width: int, height: int, bit_depth: int, color_type: int, interlaced: bool) -> int:
    """The bytes a PNG's image data inflates to, from its header: each row's filter byte and
    packed samples, for each of Adam7's seven passes when interlaced."""
    bits = _PNG_CHANNELS.get(color_type, 4) * bit_depth

    def rows(columns: int, count: int) -> int:
        return count * (1 + (columns * bits + 7) // 8) if columns and count else 0

    if not interlaced:
        return rows(width, height)
    return sum(rows((width - x + dx - 1) // dx, (height - y + dy - 1) // dy) for x, y, dx, dy in _ADAM7)


def check_compressed_data(path: str | os.PathLike[str], origin: str | os.PathLike[str]) -> None:
    """Refuse, before a decoder sees it, an image whose compressed data costs more than the image
    it declares: a PNG whose IDAT stream inflates past its header's size (a decompression bomb),
    a JPEG of more than :data:`MAX_JPEG_SCANS` scans. Reads the file in bounded pieces; damage
    it cannot follow is left for the decoder to report."""
    with open(path, "rb") as stream:
        signature = stream.read(8)
        if signature == b"\x89PNG\r\n\x1a\n":
            _check_png_inflation(stream, origin)
        elif signature.startswith(b"\xff\xd8\xff"):
            stream.seek(0)
            _check_jpeg_scans(stream, origin)


def _check_png_inflation(stream: BinaryIO, origin: str | os.PathLike[str]) -> None:
    declared: int | None = None
    inflater = zlib.decompressobj()
    inflated = chunks = 0
    while len(header := stream.read(8)) == 8:
        length, kind = struct.unpack(">I4s", header)
        chunks += 1
        if chunks > MAX_PNG_CHUNKS:  # millions of empty chunks: each costs a decoder's call
            raise InputError(f"PNG has more than {MAX_PNG_CHUNKS:,} chunks", origin)
        if kind == b"IHDR" and length == 13:
            fields = stream.read(13)
            if len(fields) < 13:
                return
            width, height, depth, color, _, _, interlace = struct.unpack(">IIBBBBB", fields)
            declared = png_data_size(width, height, depth, color, interlace == 1)
            stream.seek(4, os.SEEK_CUR)  # its CRC
            continue
        if kind == b"IEND" or (kind == b"IDAT" and (declared is None or inflater.eof)):
            return  # the end; or data the decoder refuses, or ignores, without inflating it
        if kind != b"IDAT":
            stream.seek(length + 4, os.SEEK_CUR)
            continue
        allowed = declared + PNG_INFLATE_SLACK
        while length and not inflater.eof:
            piece = stream.read(min(length, _PIECE))
            if not piece:
                return  # truncated: the decoder says so
            length -= len(piece)
            while piece and not inflater.eof:
                try:
                    inflated += len(inflater.decompress(piece, _PIECE))
                except zlib.error:
                    return  # corrupt data: the decoder says so
                if inflated > allowed:
                    raise InputError(
                        f"PNG image data inflates to more than {limits.mebibytes(allowed)}, while its header "
                        f"declares {limits.mebibytes(declared)} (a decompression bomb)",
                        origin,
                    )
                piece = inflater.unconsumed_tail
        stream.seek(length + 4, os.SEEK_CUR)  # what is left of the chunk after the stream's end, and its CRC


def _check_jpeg_scans(stream: BinaryIO, origin: str | os.PathLike[str]) -> None:
    # A start-of-scan marker (FF DA) cannot occur inside entropy-coded data, which follows each FF
    # with a 00: counting the two bytes counts the scans.
    scans, carried = 0, b""
    while piece := stream.read(_PIECE):
        window = carried + piece
        scans += window.count(b"\xff\xda")
        carried = window[-1:]  # an FF whose DA is in the next piece: counted there, once
        if scans > MAX_JPEG_SCANS:
            raise InputError(f"JPEG has more than {MAX_JPEG_SCANS} scans, each a pass over the whole image", origin)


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


def decode_file_data(data: bytes, suffix: str) -> Image | None:
    """What :func:`read_image` gives for a file holding ``data`` and named with ``suffix`` (its
    format may be chosen by it), decoded from ``data`` itself: a caller that keys a result by the
    bytes it read must not decode the file again, which may have changed since. None where
    ``data`` does not decode: :func:`read_image` of the file then says why, in its own words."""
    with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
        tmp = Path(folder) / f"image{suffix}"
        tmp.write_bytes(data)
        with _decoder_chatter():  # what decoders print goes with the error read_image reports
            try:
                return _decode(tmp)
            except InputError:
                return None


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
        check_compressed_data(p, p)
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


def png_bytes(pixels: np.ndarray, metadata: dict[str, str] | None = None) -> bytes:
    """``pixels`` encoded as a PNG file's bytes, as :func:`encode_image` writes them (OpenImageIO's
    Python binding writes only to files, with no IOProxy: hence the temporary one)."""
    with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
        path = Path(folder) / "image.png"
        encode_image(pixels, path, metadata)
        return path.read_bytes()


def encode_png(pixels: np.ndarray, metadata: dict[str, str] | None = None) -> bytes:
    """:func:`png_bytes`, memoised by content (:mod:`extrutool.core.memo`): the same pixels
    (dtype, shape and bytes) and metadata (in order: the order of the file's chunks) give the
    bytes an earlier call made, without encoding again; the encoder is deterministic, so they
    are the bytes it would make."""
    given = tuple((str(key), str(value)) for key, value in (metadata or {}).items())
    return memo.remembered("png", (pixels, given), lambda: png_bytes(pixels, metadata), size=len)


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
            check_compressed_data(path, origin)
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
    """(width, height) from a PNG's, JPEG's or WebP's header, without decoding it; None for
    other data or a header too short to say."""
    mime = image_mime(data)
    if mime == "image/png" and len(data) >= 24 and data[12:16] == b"IHDR":
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if mime == "image/jpeg":
        return _jpeg_dimensions(data)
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


#: JPEG's start-of-frame markers (C0 to CF but for DHT, JPG and DAC), which give the frame's size.
_JPEG_FRAMES = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _jpeg_dimensions(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a JPEG's frame header, walking its segments up to it."""
    at = 2
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return None
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # markers without a length
            at += 2
            continue
        length = int.from_bytes(data[at + 2 : at + 4], "big")
        if marker in _JPEG_FRAMES:
            if at + 9 > len(data):
                return None
            return int.from_bytes(data[at + 7 : at + 9], "big"), int.from_bytes(data[at + 5 : at + 7], "big")
        if marker == 0xDA or length < 2:  # scan data before any frame: nothing to say
            return None
        at += 2 + length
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
