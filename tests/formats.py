"""File formats as the tests take them apart and put them back together (the fuzzers, and tests
that read an image without the code under test), written from their specifications with nothing
but struct, zlib and json: PNG chunks with their CRCs, and GLB chunk tables."""

from __future__ import annotations

import json
import struct
import zlib

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
GLB_MAGIC = b"glTF"
JSON_CHUNK, BIN_CHUNK = b"JSON", b"BIN\0"


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png_chunks(data: bytes) -> list[tuple[bytes, bytes]] | None:
    """(type, data) of each chunk, or None when ``data`` is not a PNG whose chunks fit it."""
    if not data.startswith(PNG_SIGNATURE):
        return None
    chunks, at = [], len(PNG_SIGNATURE)
    while at < len(data):
        if at + 12 > len(data):
            return None
        length, kind = struct.unpack_from(">I4s", data, at)
        if at + 12 + length > len(data):
            return None
        chunks.append((kind, data[at + 8 : at + 8 + length]))
        at += 12 + length
    return chunks


def png_bytes(chunks: list[tuple[bytes, bytes]]) -> bytes:
    return PNG_SIGNATURE + b"".join(png_chunk(kind, data) for kind, data in chunks)


def png_rows(pixels: bytes, width: int, height: int, channels: int, bits: int = 8) -> bytes:
    """Scanlines for IDAT: each row behind filter byte 0 (none)."""
    stride = width * channels * bits // 8
    return b"".join(b"\0" + pixels[row * stride : (row + 1) * stride] for row in range(height))


def png_image(
    pixels: bytes,
    width: int,
    height: int,
    colour_type: int,
    bits: int = 8,
    text: dict[str, str] | None = None,
) -> bytes:
    """A PNG of the given pixels (row-major, channels interleaved, big-endian 16-bit samples)
    and tEXt metadata: what an image writer makes, without the image library under test."""
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[colour_type]
    header = struct.pack(">IIBBBBB", width, height, bits, colour_type, 0, 0, 0)
    chunks = [(b"IHDR", header)]
    chunks += [
        (b"tEXt", key.encode("latin-1") + b"\0" + value.encode("latin-1")) for key, value in (text or {}).items()
    ]
    chunks += [(b"IDAT", zlib.compress(png_rows(pixels, width, height, channels, bits), 9)), (b"IEND", b"")]
    return png_bytes(chunks)


def glb_chunks(data: bytes) -> list[tuple[bytes, bytes]] | None:
    """(type, data) of a GLB's chunks, or None when the header or chunk table does not fit."""
    if len(data) < 12 or data[:4] != GLB_MAGIC:
        return None
    chunks, at = [], 12
    while at < len(data):
        if at + 8 > len(data):
            return None
        length, kind = struct.unpack_from("<I4s", data, at)
        if at + 8 + length > len(data):
            return None
        chunks.append((kind, data[at + 8 : at + 8 + length]))
        at += 8 + length
    return chunks


def glb_bytes(chunks: list[tuple[bytes, bytes]], *, version: int = 2, total: int | None = None) -> bytes:
    """A GLB of these chunks (their data as given: padding is the caller's); ``total`` overrides
    the header's file length."""
    body = b"".join(struct.pack("<I4s", len(data), kind) + data for kind, data in chunks)
    return struct.pack("<4sII", GLB_MAGIC, version, 12 + len(body) if total is None else total) + body


def glb_document(document: dict, blob: bytes | None) -> bytes:
    """A well-formed GLB: the JSON padded with spaces, the binary chunk with zeros."""
    text = json.dumps(document, separators=(",", ":")).encode()
    chunks = [(JSON_CHUNK, text + b" " * (-len(text) % 4))]
    if blob is not None:
        chunks.append((BIN_CHUNK, blob + b"\0" * (-len(blob) % 4)))
    return glb_bytes(chunks)


def glb_parts(data: bytes) -> tuple[dict, bytes | None] | None:
    """The JSON (parsed) and binary chunk of a well-formed GLB, or None."""
    chunks = glb_chunks(data)
    if not chunks or chunks[0][0] != JSON_CHUNK:
        return None
    try:
        document = json.loads(chunks[0][1])
    except (ValueError, RecursionError):
        return None
    if not isinstance(document, dict):
        return None
    blob = next((chunk for kind, chunk in chunks[1:] if kind == BIN_CHUNK), None)
    return document, blob


def glb_table_problem(data: bytes) -> str | None:
    """What is wrong with a GLB's header and chunk table by the rules extrutool's reader states
    (reader.parse_gltf_bytes): the header's length is the file's, each chunk fits the file, the
    first chunk is JSON. None when the table is sound (the content may still be bad)."""
    if len(data) < 12:
        return "shorter than the GLB header"
    if struct.unpack_from("<I", data, 8)[0] != len(data):
        return "header length is not the file's length"
    at, first = 12, True
    while at < len(data):
        if at + 8 > len(data):
            return "a chunk header runs past the end"
        length, kind = struct.unpack_from("<I4s", data, at)
        if at + 8 + length > len(data):
            return f"chunk {kind!r} runs past the end"
        if first and kind != JSON_CHUNK:
            return "first chunk is not JSON"
        first = False
        at += 8 + length
    return "no chunks" if first else None
