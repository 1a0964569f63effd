"""glTF documents as they arrive, kept whole: the input side of ``unwrap`` and ``apply``.

Any input (.glb, .gltf with embedded or external buffers and images, or .obj/.ply/.stl through
trimesh) becomes one :class:`Document`: the parsed glTF with every bufferView and image moved
into a single binary buffer, so steps can read accessors and append new data, and the result
is written as one self-contained .glb. Nodes, materials, textures, extras, animations and
skins are left exactly as they were; only what a step changes is touched.

OBJ, PLY and STL files are read by :mod:`extrutool.gltf.mesh_files`; dropping accessors a step
has replaced is :mod:`extrutool.gltf.prune`.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pygltflib

from extrutool._version import __version__
from extrutool.core.errors import InputError, UsageError
from extrutool.core.fileio import GLTF_FILE_SUFFIXES, readable_file, write_bytes_atomic
from extrutool.core.images import encode_png, image_mime
from extrutool.gltf.checks import check_asset_input, unsupported_extensions_problem
from extrutool.gltf.compression import decompressed
from extrutool.gltf.constants import (
    ARRAY_BUFFER,
    CARRIED_REQUIRED_EXTENSIONS,
    COMPONENT_DTYPES,
    TRIANGLE_MODES,
)
from extrutool.gltf.links import repair_map_links
from extrutool.gltf.reader import GltfReader, read_gltf_file

MESH_FILE_SUFFIXES = (".obj", ".ply", ".stl")
INPUT_SUFFIXES = GLTF_FILE_SUFFIXES + MESH_FILE_SUFFIXES

_COMPONENT_TYPES = {np.dtype(dtype): code for code, dtype in COMPONENT_DTYPES.items()}
_KINDS = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
_ALL_TYPES = ("SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4")


@dataclass
class Document:
    """A glTF whose bufferViews all live in buffer 0, ``blob``; images are bufferViews too."""

    gltf: pygltflib.GLTF2
    blob: bytearray
    origin: Path
    _reader: GltfReader | None = field(default=None, repr=False)
    #: The input's own JSON (None for documents made in memory): :meth:`to_glb` writes back,
    #: exactly as they were, the objects no step has changed.
    source: InputJson | None = field(default=None, repr=False)

    def reader(self) -> GltfReader:
        """Bounds-checked reads of the current contents."""
        if self._reader is None:
            self.gltf.buffers[0].byteLength = len(self.blob)
            self._reader = GltfReader(self.gltf, self.origin, bytes(self.blob))
        return self._reader

    def read(self, accessor: int, expect: tuple[str, ...] = _ALL_TYPES) -> np.ndarray:
        """Accessor ``accessor`` as an (N, width) array in its stored component type (normalised
        integers stay integers here)."""
        info = self.reader().item(self.gltf.accessors, accessor, "accessor")
        normalized, info.normalized = info.normalized, False
        try:
            return self.reader().accessor(accessor, expect)
        finally:
            info.normalized = normalized

    def add_view(self, data: bytes, target: int | None = None) -> int:
        """Append ``data`` as a new bufferView (4-byte aligned) and return its index."""
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.gltf.bufferViews.append(
            pygltflib.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target)
        )
        self.blob.extend(data)
        self._reader = None
        return len(self.gltf.bufferViews) - 1

    def add_accessor(
        self,
        values: np.ndarray,
        *,
        target: int | None = ARRAY_BUFFER,
        normalized: bool = False,
        bounds: bool = False,
        kind: str | None = None,
    ) -> int:
        """Append ``values`` ((N,) or (N, width), a glTF component dtype) as a new accessor."""
        columns = values.reshape(len(values), -1)
        component = _COMPONENT_TYPES.get(values.dtype)
        if component is None:
            raise ValueError(f"no glTF component type for {values.dtype}")
        kind = kind or ("SCALAR" if values.ndim == 1 else _KINDS[columns.shape[1]])
        element = columns.shape[1] * values.dtype.itemsize
        if target == ARRAY_BUFFER and element % 4:
            # Vertex attribute elements must start on 4-byte boundaries: pad each one.
            stride = element + (-element % 4)
            padded = np.zeros((len(values), stride), np.uint8)
            padded[:, :element] = np.ascontiguousarray(columns).view(np.uint8).reshape(len(values), element)
            view = self.add_view(padded.tobytes(), target)
            self.gltf.bufferViews[view].byteStride = stride
        else:
            view = self.add_view(np.ascontiguousarray(values).tobytes(), target)
        self.gltf.accessors.append(
            pygltflib.Accessor(
                bufferView=view,
                componentType=component,
                normalized=normalized or None,
                count=len(values),
                type=kind,
                min=columns.min(axis=0).tolist() if bounds and len(values) else None,
                max=columns.max(axis=0).tolist() if bounds and len(values) else None,
            )
        )
        return len(self.gltf.accessors) - 1

    def add_png(self, pixels: np.ndarray, name: str, metadata: dict[str, str] | None = None) -> int:
        """Encode ``pixels`` as PNG into a new image; returns the image index. Pixels encoded
        before in this process are not encoded again (:func:`~extrutool.core.images.encode_png`)."""
        return self.add_png_data(encode_png(pixels, metadata), name)

    def add_png_data(self, data: bytes, name: str) -> int:
        """Embed ``data``, a PNG file's bytes, as a new image; returns the image index."""
        self.gltf.images.append(pygltflib.Image(bufferView=self.add_view(data), mimeType="image/png", name=name))
        return len(self.gltf.images) - 1

    def use_extension(self, name: str, required: bool = False) -> None:
        if name not in self.gltf.extensionsUsed:
            self.gltf.extensionsUsed.append(name)
        if required and name not in self.gltf.extensionsRequired:
            self.gltf.extensionsRequired.append(name)

    def to_glb(self) -> bytes:
        """The document as one binary glTF file. Objects no step has changed (materials,
        textures, images, nodes, ...) are written as the input had them, not rewritten with
        pygltflib's explicit defaults; the input's generator is kept, with extrutool's appended."""
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.gltf.buffers = [pygltflib.Buffer(byteLength=len(self.blob))]
        for accessor in self.gltf.accessors:
            if accessor.bufferView is None:
                accessor.byteOffset = None  # pygltflib's default 0 is invalid without a bufferView
        for name in ("extensionsUsed", "extensionsRequired"):
            if not getattr(self.gltf, name):
                setattr(self.gltf, name, [])
        written = json.loads(self.gltf.gltf_to_json())
        if self.source is not None:
            self.source.restore_unchanged(written)
        written["asset"]["generator"] = _generator(self._input_generator())
        self._reader = None
        return _glb(written, bytes(self.blob))

    def _input_generator(self) -> str | None:
        generator = self.gltf.asset.generator
        given = None if self.source is None else self.source.generator
        if generator == _PYGLTFLIB_GENERATOR and given != generator:
            return None  # pygltflib's stand-in for an asset that named no generator
        return generator

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the document to ``path`` (.glb) atomically."""
        return write_bytes_atomic(path, self.to_glb())


#: What pygltflib puts in ``asset.generator`` when an asset gives none.
_PYGLTFLIB_GENERATOR = pygltflib.Asset().generator

#: The top-level arrays whose objects no step renumbers: an object at the same index that
#: pygltflib reads the same as the input's is the input's object. (Accessors and bufferViews are
#: renumbered by pruning, and every bufferView moves into the one buffer.)
_KEPT_ARRAYS = (
    "materials",
    "textures",
    "samplers",
    "images",
    "nodes",
    "meshes",
    "scenes",
    "cameras",
    "skins",
    "animations",
)


@dataclass(frozen=True)
class InputJson:
    """An input's objects of :data:`_KEPT_ARRAYS` twice: as its file has them, and as pygltflib
    wrote them just after reading them (its explicit defaults spelled out, "alphaMode": "OPAQUE",
    "doubleSided": false, ...); and its generator."""

    given: dict[str, list]
    as_read: dict[str, list]
    generator: str | None

    def restore_unchanged(self, written: dict) -> None:
        """Put the file's own JSON back into ``written`` (pygltflib's JSON of the document) for
        every object that is unchanged: pygltflib writes it as it wrote the object just read.
        Only what pygltflib cannot tell apart (defaults spelled out or left out, properties it
        drops) comes from the file."""
        for name, originals in self.given.items():
            current, read = written.get(name), self.as_read.get(name)
            if not isinstance(current, list) or not isinstance(read, list) or len(read) != len(originals):
                continue
            for index, (original, normalised) in enumerate(zip(originals, read, strict=True)):
                if index < len(current) and current[index] == normalised:
                    current[index] = original


def _input_json(path: Path, gltf: pygltflib.GLTF2) -> InputJson | None:
    """The :class:`InputJson` of the .glb or .gltf file at ``path``, already read and checked
    once as ``gltf`` (which no step has changed yet); None if the file no longer reads."""
    try:
        with path.open("rb") as stream:
            head = stream.read(20)
            binary = head[:4] == b"glTF"  # then the JSON chunk's length, and the chunk
            data = stream.read(struct.unpack_from("<I", head, 12)[0]) if binary else head + stream.read()
        found = json.loads(data.decode("utf-8"))
    except (OSError, ValueError, struct.error):
        return None
    if not isinstance(found, dict):
        return None
    given = {name: found[name] for name in _KEPT_ARRAYS if isinstance(found.get(name), list) and found[name]}
    # Only the kept arrays, written as to_glb writes the whole document (pygltflib's parse of the
    # JSON again would take ten times as long as this).
    kept = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0"), **{name: getattr(gltf, name) or [] for name in given})
    as_read = json.loads(kept.gltf_to_json())
    asset = found.get("asset")
    generator = asset.get("generator") if isinstance(asset, dict) else None
    return InputJson(given, as_read, generator if isinstance(generator, str) else None)


def _glb(document: dict, blob: bytes) -> bytes:
    """A binary glTF file: the JSON chunk (padded with spaces) and the BIN chunk (blob, 4-byte aligned)."""
    text = json.dumps(document, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    length = 12 + 8 + len(text) + 8 + len(blob)
    return b"".join(
        (
            struct.pack("<4sII", b"glTF", 2, length),
            struct.pack("<I4s", len(text), b"JSON"),
            text,
            struct.pack("<I4s", len(blob), b"BIN\0"),
            blob,
        )
    )


def _generator(previous: str | None) -> str:
    """extrutool's name appended to the input's generator ("Blender I/O ...; extrutool X"), in
    place of an earlier extrutool's rather than after it."""
    mine = f"extrutool {__version__}"
    kept = [entry.strip() for entry in (previous or "").split(";")]
    kept = [entry for entry in kept if entry and not entry.startswith("extrutool")]
    return "; ".join([*kept, mine])


def empty_document(origin: str | os.PathLike[str] = "asset.glb") -> Document:
    """A document with one empty scene, for geometry built in memory."""
    gltf = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0"),
        scene=0,
        scenes=[pygltflib.Scene(nodes=[])],
        buffers=[pygltflib.Buffer(byteLength=0)],
        extensionsUsed=[],
        extensionsRequired=[],
    )
    return Document(gltf, bytearray(), Path(origin))


def _consolidated(gltf: pygltflib.GLTF2, blob: bytes | None, origin: Path) -> Document:
    """Move every bufferView and image of ``gltf`` into one new binary buffer."""
    if not gltf.asset or not str(gltf.asset.version).startswith("2."):
        raise InputError("not a glTF 2.0 asset (asset.version must be 2.x)", origin)
    reader = GltfReader(gltf, origin, blob)
    check_asset_input(reader)
    if (plain := decompressed(reader)) is not None:  # Draco or meshopt: written back decoded
        gltf, blob = plain
        reader = GltfReader(gltf, origin, blob)
    image_data = [reader.image_bytes(index) for index in range(len(gltf.images or []))]
    views = [reader.view_bytes(index)[0] for index in range(len(gltf.bufferViews or []))]
    # Views may overlap, but each is copied into the new buffer: views covering their buffers many
    # times over would make a file many times the input's size.
    covered, held = sum(len(view) for view in views), sum(len(reader.buffer(i)) for i in range(len(gltf.buffers or [])))
    if covered > 4 * held + (1 << 20):
        raise InputError(f"bufferViews cover {covered:,} bytes, more than 4x their buffers' {held:,}", origin)
    document = Document(gltf, bytearray(), origin)
    gltf.buffers = [pygltflib.Buffer(byteLength=0)]
    for view, data in zip(gltf.bufferViews or [], views, strict=True):
        document.blob.extend(b"\0" * (-len(document.blob) % 4))
        view.buffer, view.byteOffset = 0, len(document.blob)
        document.blob.extend(data)
    for image, data in zip(gltf.images or [], image_data, strict=True):
        if image.bufferView is None:
            image.bufferView, image.uri = document.add_view(data), None
            image.mimeType = image.mimeType or image_mime(data) or "application/octet-stream"
    gltf.buffers[0].byteLength = len(document.blob)
    for name in ("accessors", "bufferViews", "images", "materials", "meshes", "nodes", "textures", "samplers"):
        if getattr(gltf, name) is None:
            setattr(gltf, name, [])
    return document


def load_document(path: str | os.PathLike[str], *, repair_links: bool = True) -> Document:
    """Read any supported input as a :class:`Document` (OBJ, PLY and STL through trimesh).
    ``repair_links``: repair, or refuse, the extrutool materials' stale map links now
    (:func:`~extrutool.gltf.links.repair_map_links`); ``apply`` does it itself once it knows
    which materials it gives a new map."""
    p = readable_file(path)
    suffix = p.suffix.lower()
    if suffix not in INPUT_SUFFIXES:
        raise UsageError(f"unsupported mesh type {suffix or '(none)'}: use one of {', '.join(INPUT_SUFFIXES)}", p)
    if suffix in GLTF_FILE_SUFFIXES:
        gltf, blob = read_gltf_file(p)
        # Images in formats extrutool cannot decode are carried into the output as they are.
        problem = unsupported_extensions_problem(gltf, carried=CARRIED_REQUIRED_EXTENSIONS)
        if problem:
            raise InputError(problem, p)
    else:
        from extrutool.gltf.mesh_files import mesh_file_document  # it imports this module

        return mesh_file_document(p, suffix)
    source = _input_json(p, gltf)  # before _consolidated changes gltf
    document = _consolidated(gltf, blob, p)
    document.source = source
    if repair_links:  # before any step: the links it writes back must be sound
        repair_map_links(document)
    return document


def triangle_primitives(document: Document) -> list[tuple[int, int, pygltflib.Primitive]]:
    """(mesh index, primitive index, primitive) of every triangle-list primitive."""
    found = []
    for mesh_index, mesh in enumerate(document.gltf.meshes):
        for number, primitive in enumerate(mesh.primitives):
            if primitive.mode in TRIANGLE_MODES:
                found.append((mesh_index, number, primitive))
    return found


def primitive_indices(document: Document, primitive: pygltflib.Primitive, name: str) -> np.ndarray:
    """The primitive's triangles as (M, 3) int64 vertex indices, checked."""
    count = len(document.read(primitive.attributes.POSITION, ("VEC3",)))
    if primitive.indices is None:
        indices = np.arange(count, dtype=np.int64)
    else:
        indices = document.read(primitive.indices, ("SCALAR",)).reshape(-1).astype(np.int64)
    if len(indices) % 3 or (len(indices) and (indices.min() < 0 or indices.max() >= count)):
        raise InputError(f"primitive {name} has indices outside its {count} vertices", document.origin)
    return indices.reshape(-1, 3)


def attribute_names(primitive: pygltflib.Primitive) -> list[str]:
    """The names of the vertex attributes a primitive has (POSITION, NORMAL, TEXCOORD_0, ...)."""
    # Custom attributes (_BATCHID, _FEATURE_ID_0, ...) are attributes too; pygltflib keeps them as
    # instance attributes, and nothing else on the object is an integer.
    values = vars(primitive.attributes).items()
    return [name for name, value in values if isinstance(value, int) and not isinstance(value, bool)]
