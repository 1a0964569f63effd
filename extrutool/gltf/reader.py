"""The checked glTF reader: parsing .glb/.gltf bytes within the input limits, and bounds-checked
access to buffers, accessors and images (external files only from inside the asset's folder).

What is read from it: the scene ``preview`` renders (:mod:`extrutool.gltf.scene`) and the
documents ``apply`` and ``unwrap`` rewrite (:mod:`extrutool.gltf.document`).
"""

from __future__ import annotations

import base64
import json
import math
import os
import stat
import struct
import sys
from pathlib import Path

import numpy as np
import pygltflib

from extrutool.core import limits
from extrutool.core.errors import InputError, refusal_or_internal
from extrutool.core.fileio import check_file_size, misnamed, readable_file
from extrutool.core.images import decode_image_bytes, image_suffix
from extrutool.gltf.compression import decode_meshopt_view, is_fallback_buffer, meshopt_extension
from extrutool.gltf.constants import ACCESSOR_WIDTHS, COMPONENT_DTYPES, TEXTURE_WEBP
from extrutool.gltf.schema import check_document_types, check_json_types


class GltfReader:
    """Bounds-checked access to a parsed glTF's buffers, accessors and images."""

    def __init__(self, gltf: pygltflib.GLTF2, origin: Path, blob: bytes | None) -> None:
        self.gltf, self.origin, self.blob = gltf, origin, blob
        self._buffers: dict[int, bytes] = {}
        # Compressed data, decoded once (extrutool.gltf.compression): meshopt bufferViews' bytes,
        # and Draco primitives' accessors as stored (before normalisation).
        self.decoded_views: dict[int, bytes] = {}
        self.decoded_accessors: dict[int, np.ndarray] = {}
        self.compressed_size_checked = False

    def fail(self, problem: str) -> InputError:
        return InputError(problem, self.origin)

    def item(self, items: list, index: object, kind: str):
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items or []):
            raise self.fail(f"{kind} index {index!r} is out of range")
        return items[index]

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            buffer = self.item(self.gltf.buffers, index, "buffer")
            self._buffers[index] = self._buffer_bytes(buffer, index)
        return self._buffers[index]

    def _buffer_bytes(self, buffer: pygltflib.Buffer, index: int) -> bytes:
        uri = buffer.uri
        if uri is None and is_fallback_buffer(buffer):
            raise self.fail(
                f"buffer {index} is a meshopt fallback that holds no data, yet a bufferView without "
                "meshopt compression reads it (did a tool drop the bufferView's extension?)"
            )
        if uri is None:
            if index != 0 or self.blob is None:
                raise self.fail(f"buffer {index} has no uri and there is no GLB binary chunk")
            data = self.blob
        elif uri.startswith("data:"):
            if ";base64" not in uri.split(",", 1)[0]:
                raise self.fail(f"buffer {index}: only base64 data URIs are supported")
            data = self._data_uri(uri, f"buffer {index}")
        else:
            data = self._external(uri, f"buffer {index}")
        if buffer.byteLength is None or len(data) < buffer.byteLength:
            raise self.fail(f"buffer {index} declares {buffer.byteLength} bytes but holds {len(data)}")
        return data[: buffer.byteLength]

    def _data_uri(self, uri: str, what: str) -> bytes:
        """A base64 data URI's bytes, refused before decoding when they would pass the limit."""
        payload = uri.partition(",")[2]
        allowed = limits.current().data_uri_bytes
        if len(payload) // 4 * 3 > allowed:
            raise self.fail(
                f"{what}: data URI of {limits.mebibytes(len(payload) // 4 * 3)} is over the limit of "
                f"{limits.mebibytes(allowed)} (raise it with --max-data-uri-mb)"
            )
        try:
            return base64.b64decode(payload, validate=True)
        except ValueError:
            raise self.fail(f"{what}: data URI is not valid base64") from None

    def _external(self, uri: str, what: str) -> bytes:
        from urllib.parse import unquote, urlparse

        shown = repr(uri) if len(uri) <= 120 else repr(uri[:117] + "...")
        if urlparse(uri).scheme:
            raise self.fail(f"{what}: external URI {shown} is not a relative file path; refusing to fetch it")
        relative = Path(unquote(uri))
        if "\0" in str(relative):
            raise self.fail(f"{what}: URI {shown} holds a NUL character")
        folder = self.origin.resolve().parent
        try:
            resolved = (folder / relative).resolve()
            inside = not relative.is_absolute() and folder in resolved.parents
            present = inside and resolved.exists()  # a FIFO or device is refused as such when opened
        except (OSError, ValueError, RuntimeError):  # too long, a symlink loop, ...
            raise self.fail(f"{what}: URI {shown} cannot be resolved to a file beside the asset") from None
        if not inside:
            raise self.fail(f"{what}: URI {shown} points outside the asset's folder")
        if not present:
            raise self.fail(f"{what}: file {shown} not found beside the asset")
        return self._regular_file_bytes(resolved, shown, what)

    def _regular_file_bytes(self, resolved: Path, shown: str, what: str) -> bytes:
        """The bytes of the file at ``resolved``, opened without following a last-moment swap to
        a FIFO or device (which would block the read, or never end) and checked to be a regular
        file once open: the check and the read are of the same file."""
        try:
            descriptor = os.open(resolved, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        except OSError as error:
            raise self.fail(f"{what}: file {shown} cannot be opened ({error.strerror})") from None
        with open(descriptor, "rb") as stream:
            status = os.fstat(descriptor)
            if not stat.S_ISREG(status.st_mode):
                raise self.fail(f"{what}: {shown} is not a regular file")
            check_file_size(resolved, self.origin, what)
            return stream.read(status.st_size)  # what was checked, even if the file grows meanwhile

    def view_bytes(self, index: int) -> tuple[bytes, pygltflib.BufferView]:
        view = self.item(self.gltf.bufferViews, index, "bufferView")
        if meshopt_extension(view) is not None:  # decoded in place of the (fallback) buffer's bytes
            if index not in self.decoded_views:
                self.decoded_views[index] = decode_meshopt_view(self, index, view)
            return memoryview(self.decoded_views[index]), view
        data = self.buffer(view.buffer)
        start, length = view.byteOffset or 0, view.byteLength
        if length is None or start < 0 or start + length > len(data):
            raise self.fail(f"bufferView {index} runs past the end of buffer {view.buffer}")
        return memoryview(data)[start : start + length], view

    def accessor(self, index: int, expect: tuple[str, ...]) -> np.ndarray:
        accessor = self.item(self.gltf.accessors, index, "accessor")
        if accessor.type not in expect:
            raise self.fail(f"accessor {index} has type {accessor.type}, expected {' or '.join(expect)}")
        dtype = COMPONENT_DTYPES.get(accessor.componentType)
        if dtype is None:
            raise self.fail(f"accessor {index} has unknown componentType {accessor.componentType}")
        width, count = ACCESSOR_WIDTHS[accessor.type], accessor.count or 0
        if index in self.decoded_accessors:  # a Draco primitive's, decoded by compression.decode_draco
            values = self.decoded_accessors[index]
        elif accessor.bufferView is None:
            # All zeros but for sparse substitutions: memory made from nothing, so it must come
            # with substitutions and stay within what a decoded data URI may take.
            if accessor.sparse is None:
                raise self.fail(f"accessor {index} has neither a bufferView nor sparse values")
            made = count * width * np.dtype(dtype).itemsize
            allowed = limits.current().data_uri_bytes
            if made > allowed:
                raise self.fail(
                    f"accessor {index} declares {limits.mebibytes(made)} of zeros with no bufferView, over the limit "
                    f"of {limits.mebibytes(allowed)} (raise it with --max-data-uri-mb)"
                )
            values = np.zeros((count, width), dtype)
        else:
            values = self._dense(accessor, index, dtype, width, count)
        if accessor.sparse is not None:
            values = self._with_sparse(accessor, index, values.copy(), dtype, width)
        if accessor.normalized and dtype != np.float32:
            top = float(np.iinfo(dtype).max)
            values = np.maximum(values.astype(np.float32) / top, -1.0)
        return values

    def _with_sparse(self, accessor, index: int, values: np.ndarray, dtype, width: int) -> np.ndarray:
        """Apply a sparse accessor's substitutions to its base values."""
        sparse = accessor.sparse
        count = sparse.count or 0
        if sparse.indices is None or sparse.values is None:
            raise self.fail(f"accessor {index}: sparse needs both indices and values")
        index_type = COMPONENT_DTYPES.get(sparse.indices.componentType)
        if index_type not in (np.uint8, np.uint16, np.uint32) or count < 0 or count > len(values):
            raise self.fail(f"accessor {index}: sparse indices are malformed")
        where = self._packed(sparse.indices.bufferView, sparse.indices.byteOffset, index_type, 1, count, index)
        new = self._packed(sparse.values.bufferView, sparse.values.byteOffset, dtype, width, count, index)
        where = where.reshape(-1).astype(np.int64)
        if count and (where.min() < 0 or where.max() >= len(values)):
            raise self.fail(f"accessor {index}: sparse indices point past its {len(values)} elements")
        values[where] = new
        return values

    def _packed(self, view_index, offset, dtype, width: int, count: int, index: int) -> np.ndarray:
        data, _ = self.view_bytes(view_index)
        start = offset or 0
        size = np.dtype(dtype).itemsize * width * count
        if start < 0 or start + size > len(data):
            raise self.fail(f"accessor {index}: sparse data runs past its bufferView")
        return np.frombuffer(data, dtype, count=width * count, offset=start).reshape(count, width)

    def _dense(self, accessor, index: int, dtype, width: int, count: int) -> np.ndarray:
        data, view = self.view_bytes(accessor.bufferView)
        itemsize = np.dtype(dtype).itemsize
        stride = view.byteStride or itemsize * width
        if stride < itemsize * width:  # elements would overlap: a small buffer read many times over
            raise self.fail(
                f"accessor {index}: byteStride {stride} is smaller than its {itemsize * width}-byte elements"
            )
        start = accessor.byteOffset or 0
        needed = start + (count - 1) * stride + itemsize * width if count else 0
        if count < 0 or needed > len(data):
            raise self.fail(f"accessor {index} needs {needed} bytes but its bufferView holds {len(data)}")
        raw = np.lib.stride_tricks.as_strided(
            np.frombuffer(data, np.uint8, count=len(data) - start, offset=start) if count else np.zeros(0, np.uint8),
            shape=(count, width * itemsize),
            strides=(stride, 1),
        )
        return np.ascontiguousarray(raw).view(dtype).reshape(count, width)

    def image_bytes(self, index: int) -> bytes:
        """The encoded bytes of image ``index`` (from its bufferView, data URI or file beside),
        read once: the input checks and the copy into a new document share them."""
        cache = self.__dict__.setdefault("_image_bytes", {})
        if index not in cache:
            cache[index] = self._read_image_bytes(index)
        return cache[index]

    def _read_image_bytes(self, index: int) -> bytes:
        image = self.item(self.gltf.images, index, "image")
        if image.bufferView is not None:
            return bytes(self.view_bytes(image.bufferView)[0])
        if image.uri and image.uri.startswith("data:"):
            return self._data_uri(image.uri, f"image {index}")
        if image.uri:
            return self._external(image.uri, f"image {index}")
        raise self.fail(f"image {index} has neither bufferView nor uri")

    def texture_pixels(self, texture_index: int) -> np.ndarray:
        """The decoded pixels of a texture (decoded once: atlas tiles share one)."""
        cache = self.__dict__.setdefault("_decoded", {})
        if texture_index not in cache:
            cache[texture_index] = self._decode_texture(texture_index)
        return cache[texture_index]

    def _decode_texture(self, texture_index: int) -> np.ndarray:
        texture = self.item(self.gltf.textures, texture_index, "texture")
        return self.image_pixels(texture_image(texture))

    def image_pixels(self, image_index: int, *, keep: bool = True) -> np.ndarray:
        """The decoded pixels of image ``image_index``: uint8 levels for an 8-bit image (its
        exact stored levels), float32 in [0, 1] for a 16-bit one. Kept for the next call unless
        ``keep`` is false (an image looked at once, such as a candidate for a lost map)."""
        cache = self.__dict__.setdefault("_decoded_images", {})
        if image_index in cache:
            return cache[image_index]
        data = self.image_bytes(image_index)
        image = decode_image_bytes(data, image_suffix(data), self.origin)
        pixels = np.rint(image.pixels * 255.0).astype(np.uint8) if image.bits == 8 else image.pixels
        if keep:
            cache[image_index] = pixels
        return pixels


def texture_image(texture: pygltflib.Texture) -> int | None:
    """The image a texture draws: its ``EXT_texture_webp`` image where it has one (the
    extension's rule for a reader that decodes WebP), else its core ``source``."""
    webp = texture.extensions.get(TEXTURE_WEBP) if isinstance(texture.extensions, dict) else None
    source = webp.get("source") if isinstance(webp, dict) else None
    if isinstance(source, int) and not isinstance(source, bool):
        return source
    return texture.source


def finite_numbers(value: object, count: int) -> np.ndarray | None:
    """``value`` as ``count`` finite floats, or None when it is anything else."""
    if not isinstance(value, (list, tuple)) or len(value) != count:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return None
    array = np.asarray(value, np.float64)
    return array if np.isfinite(array).all() else None


def read_gltf_file(path: Path) -> tuple[pygltflib.GLTF2, bytes | None]:
    """Parse a .glb or .gltf file (checked by :func:`~extrutool.core.fileio.readable_file`)."""
    return parse_gltf_bytes(readable_file(path).read_bytes(), path)


#: How deep a glTF's JSON may nest. glTF's own objects nest a handful of levels, and extras
#: rarely more than a few; copies and walks of the document (deepcopy, pygltflib, json) recurse,
#: so a file nested thousands deep would end in a RecursionError in one of them.
MAX_JSON_DEPTH = 100


def _strict_json(text: bytes | str) -> object:
    """The JSON as JSON defines it: ``NaN`` and ``Infinity``, which Python's parser accepts and
        no glTF may hold, are refused (a writer would fail on them later), and so is a number too
        large for a double (``1e400``, which Python reads as infinity, or the same as an integer's
    digits), wherever it is: extras too."""

    def refuse(constant: str) -> None:
        raise ValueError(f"{constant} is not a JSON number")

    def finite(text: str) -> float:
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"{text[:40]} is out of a double's range")
        return value

    def integer(text: str) -> int:
        value = int(text)
        if abs(value) > sys.float_info.max:  # 1 followed by 400 zeros: no double holds it either
            raise ValueError(f"{text[:40]}... is out of a double's range")
        return value

    try:
        return json.loads(text, parse_constant=refuse, parse_float=finite, parse_int=integer)
    except RecursionError:
        raise ValueError(f"JSON nests more than {MAX_JSON_DEPTH} levels deep") from None


def _check_object_count(document: object, path: Path) -> None:
    """Count the JSON's objects and arrays (fast) before pygltflib builds a dataclass of each
    (slow: a few megabytes of empty nodes would take it hours), and bound how deep they nest."""
    allowed = limits.current().gltf_objects
    pending, seen = [(document, 1)], 0
    while pending:
        value, depth = pending.pop()
        if isinstance(value, dict):
            pending.extend((child, depth + 1) for child in value.values())
        elif isinstance(value, list):
            pending.extend((child, depth + 1) for child in value)
        else:
            continue
        if depth > MAX_JSON_DEPTH:
            raise InputError(f"not a valid glTF file (JSON nests more than {MAX_JSON_DEPTH} levels deep)", path)
        seen += 1
        if seen > allowed:
            raise InputError(
                f"glTF holds more than {allowed:,} JSON objects and arrays (raise the limit with --max-gltf-objects)",
                path,
            )


def _check_glb_chunks(data: bytes) -> None:
    """A GLB's chunk lengths must fit the file (pygltflib would slice short and read on)."""
    at = 12
    while at < len(data):
        if at + 8 > len(data):
            raise ValueError("GLB chunk header runs past the end of the file")
        length, kind = struct.unpack_from("<I4s", data, at)
        if at + 8 + length > len(data):
            raise ValueError(
                f"GLB {kind.decode('ascii', 'replace')!r} chunk of {length} bytes runs past the end of the file"
            )
        if at == 12 and kind != b"JSON":
            raise ValueError("GLB's first chunk is not JSON")
        at += 8 + length


def parse_gltf_bytes(data: bytes, path: Path) -> tuple[pygltflib.GLTF2, bytes | None]:
    """Parse .glb or .gltf bytes (``path`` names them in errors); the GLB binary chunk, if any."""
    binary = data[:4] == b"glTF"
    try:
        if binary:
            if len(data) < 12 or struct.unpack_from("<I", data, 8)[0] != len(data):
                raise ValueError("GLB header length does not match the file size")
            _check_glb_chunks(data)
            document = _strict_json(data[20 : 20 + struct.unpack_from("<I", data, 12)[0]])
        else:
            document = _strict_json(data.decode("utf-8"))
    except (ValueError, UnicodeDecodeError, struct.error) as error:
        raise InputError(f"not a valid glTF file{_why(error, path)}", path) from None
    _check_object_count(document, path)
    # Every object, array and integer of the JSON where pygltflib expects one: what pygltflib
    # still fails on is then a bug (or a broken install), not the input's doing.
    check_json_types(document, path)
    try:
        if binary:
            gltf = pygltflib.GLTF2.load_from_bytes(data)
            blob = gltf.binary_blob()
        else:
            gltf, blob = pygltflib.GLTF2.from_json(data.decode("utf-8")), None
    except Exception as error:  # pygltflib raises many types for what it cannot read
        raise refusal_or_internal(error, f"not a valid glTF file{_why(error, path)}", path) from None
    check_document_types(gltf, path)
    return gltf, blob


def _why(error: BaseException, path: Path) -> str:
    """What a refusal of ``path`` as glTF adds: what the file really is, or the parser's words."""
    words = str(error).strip().splitlines()
    return misnamed(path, ("a binary glTF asset (.glb)",)) or f" ({words[0][:160] if words else type(error).__name__})"
