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

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pygltflib

from extrutool._version import __version__
from extrutool.core.errors import InputError, UsageError
from extrutool.core.fileio import readable_file, write_bytes_atomic
from extrutool.core.images import encode_image
from extrutool.gltf.checks import check_asset_input
from extrutool.gltf.constants import (
    ARRAY_BUFFER,
    COMPONENT_DTYPES,
    GLTF_SUFFIXES,
    SUPPORTED_REQUIRED_EXTENSIONS,
    TRIANGLE_MODES,
)
from extrutool.gltf.reader import GltfReader, read_gltf_file

MESH_FILE_SUFFIXES = (".obj", ".ply", ".stl")
INPUT_SUFFIXES = GLTF_SUFFIXES + MESH_FILE_SUFFIXES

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
        """Encode ``pixels`` as PNG into a new image; returns the image index."""
        with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
            path = Path(folder) / "image.png"
            encode_image(pixels, path, metadata)
            data = path.read_bytes()
        self.gltf.images.append(pygltflib.Image(bufferView=self.add_view(data), mimeType="image/png", name=name))
        return len(self.gltf.images) - 1

    def use_extension(self, name: str, required: bool = False) -> None:
        if name not in self.gltf.extensionsUsed:
            self.gltf.extensionsUsed.append(name)
        if required and name not in self.gltf.extensionsRequired:
            self.gltf.extensionsRequired.append(name)

    def to_glb(self) -> bytes:
        """The document as one binary glTF file."""
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        self.gltf.buffers = [pygltflib.Buffer(byteLength=len(self.blob))]
        self.gltf.asset.generator = _generator(self.gltf.asset.generator)
        for accessor in self.gltf.accessors:
            if accessor.bufferView is None:
                accessor.byteOffset = None  # pygltflib's default 0 is invalid without a bufferView
        for name in ("extensionsUsed", "extensionsRequired"):
            if not getattr(self.gltf, name):
                setattr(self.gltf, name, [])
        self.gltf.set_binary_blob(bytes(self.blob))
        self._reader = None
        return b"".join(self.gltf.save_to_bytes())

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the document to ``path`` (.glb) atomically."""
        return write_bytes_atomic(path, self.to_glb())


def _generator(previous: str | None) -> str:
    mine = f"extrutool {__version__}"
    if not previous or previous.startswith("extrutool"):
        return mine
    return f"{previous}; {mine}"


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


def _mime(data: bytes) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return "application/octet-stream"


def _consolidated(gltf: pygltflib.GLTF2, blob: bytes | None, origin: Path) -> Document:
    """Move every bufferView and image of ``gltf`` into one new binary buffer."""
    if not gltf.asset or not str(gltf.asset.version).startswith("2."):
        raise InputError("not a glTF 2.0 asset (asset.version must be 2.x)", origin)
    reader = GltfReader(gltf, origin, blob)
    check_asset_input(reader)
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
            image.mimeType = image.mimeType or _mime(data)
    gltf.buffers[0].byteLength = len(document.blob)
    for name in ("accessors", "bufferViews", "images", "materials", "meshes", "nodes", "textures", "samplers"):
        if getattr(gltf, name) is None:
            setattr(gltf, name, [])
    return document


def load_document(path: str | os.PathLike[str]) -> Document:
    """Read any supported input as a :class:`Document` (OBJ, PLY and STL through trimesh)."""
    p = readable_file(path)
    suffix = p.suffix.lower()
    if suffix not in INPUT_SUFFIXES:
        raise UsageError(f"unsupported mesh type {suffix or '(none)'}: use one of {', '.join(INPUT_SUFFIXES)}", p)
    if suffix in GLTF_SUFFIXES:
        gltf, blob = read_gltf_file(p)
        unsupported = sorted(set(gltf.extensionsRequired or []) - SUPPORTED_REQUIRED_EXTENSIONS)
        if unsupported:
            raise InputError(f"asset requires unsupported extension(s): {', '.join(unsupported)}", p)
    else:
        from extrutool.gltf.mesh_files import mesh_file_document  # it imports this module

        return mesh_file_document(p, suffix)
    return _consolidated(gltf, blob, p)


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
