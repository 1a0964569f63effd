"""Reading glTF 2.0: the scene ``preview`` renders, and the checked reader under it.

Reading walks the default scene's node tree, decodes accessors with bounds checks and resolves
each material's extrutool extras, so the preview renders exactly what was shipped. (Writing is
:mod:`extrutool.document` and :mod:`extrutool.attach`.)
"""

from __future__ import annotations

import base64
import json
import math
import os
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pygltflib

from . import limits
from .camera import Camera
from .errors import InputError, UsageError
from .fileio import check_file_size, misnamed, readable_file
from .gltf_schema import check_document_types
from .images import check_image_bytes, decode_image_bytes
from .material import DEFAULT_BASE_COLOR, ExtrusionMaterial, material_from_extras
from .mesh import SurfaceMesh, surface_mesh

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
FLOAT, UNSIGNED_INT = 5126, 5125
NEAREST, LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT = 9728, 9729, 9987, 10497
TEXTURE_TRANSFORM = "KHR_texture_transform"

#: Extensions this reader understands; an asset *requiring* any other is refused. Quantized
#: attributes (KHR_mesh_quantization) are integer accessors, which the reader converts anyway.
SUPPORTED_REQUIRED_EXTENSIONS = frozenset({TEXTURE_TRANSFORM, "KHR_mesh_quantization"})


@dataclass(frozen=True)
class Primitive:
    """One drawable primitive in world space, with its extrusion parameters if it has any."""

    mesh: SurfaceMesh
    base_color: tuple[float, float, float, float]
    extrusion: ExtrusionMaterial | None = None
    map_pixels: np.ndarray | None = None  # H x W x 4 as stored: uint8 levels, or float32 in [0, 1]
    double_sided: bool = False


@dataclass(frozen=True)
class Scene:
    primitives: tuple[Primitive, ...]
    #: The asset's own perspective cameras by node name (or camera name), in world space.
    cameras: Mapping[str, Camera] = field(default_factory=dict, compare=False)
    #: Cameras the asset names but extrutool cannot look through, with the reason (an
    #: orthographic one, a yfov out of range): refused when asked for, harmless otherwise.
    camera_problems: Mapping[str, str] = field(default_factory=dict, compare=False)

    @property
    def bounds(self) -> np.ndarray:
        """Bounds of all geometry, grown by the extrusion depth (the volume under the surface)."""
        lows, highs = [], []
        for primitive in self.primitives:
            box = primitive.mesh.bounds
            grow = primitive.extrusion.depth if primitive.extrusion else 0.0
            lows.append(box[0] - grow)
            highs.append(box[1] + grow)
        return np.stack([np.min(lows, axis=0), np.max(highs, axis=0)])


# ---------------------------------------------------------------------------------------------
# Reading

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class GltfReader:
    """Bounds-checked access to a parsed glTF's buffers, accessors and images."""

    def __init__(self, gltf: pygltflib.GLTF2, origin: Path, blob: bytes | None) -> None:
        self.gltf, self.origin, self.blob = gltf, origin, blob
        self._buffers: dict[int, bytes] = {}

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
            present = inside and resolved.is_file()
        except (OSError, ValueError, RuntimeError):  # too long, a symlink loop, ...
            raise self.fail(f"{what}: URI {shown} cannot be resolved to a file beside the asset") from None
        if not inside:
            raise self.fail(f"{what}: URI {shown} points outside the asset's folder")
        if not present:
            raise self.fail(f"{what}: file {shown} not found beside the asset")
        check_file_size(resolved, self.origin, what)
        return resolved.read_bytes()

    def view_bytes(self, index: int) -> tuple[bytes, pygltflib.BufferView]:
        view = self.item(self.gltf.bufferViews, index, "bufferView")
        data = self.buffer(view.buffer)
        start, length = view.byteOffset or 0, view.byteLength
        if length is None or start < 0 or start + length > len(data):
            raise self.fail(f"bufferView {index} runs past the end of buffer {view.buffer}")
        return memoryview(data)[start : start + length], view

    def accessor(self, index: int, expect: tuple[str, ...]) -> np.ndarray:
        accessor = self.item(self.gltf.accessors, index, "accessor")
        if accessor.type not in expect:
            raise self.fail(f"accessor {index} has type {accessor.type}, expected {' or '.join(expect)}")
        dtype = _COMPONENTS.get(accessor.componentType)
        if dtype is None:
            raise self.fail(f"accessor {index} has unknown componentType {accessor.componentType}")
        width, count = _WIDTHS[accessor.type], accessor.count or 0
        if accessor.bufferView is None:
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
        index_type = _COMPONENTS.get(sparse.indices.componentType)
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
        data = self.image_bytes(texture.source)
        suffix = ".png" if data[:8] == b"\x89PNG\r\n\x1a\n" else ".jpg"
        image = decode_image_bytes(data, suffix, self.origin)
        if image.bits == 8:  # keep 8-bit maps as their exact stored levels
            return np.rint(image.pixels * 255.0).astype(np.uint8)
        return image.pixels


def _numbers(value: object, count: int) -> np.ndarray | None:
    """``value`` as ``count`` finite floats, or None when it is anything else."""
    if not isinstance(value, (list, tuple)) or len(value) != count:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return None
    array = np.asarray(value, np.float64)
    return array if np.isfinite(array).all() else None


def _node_matrix(node: pygltflib.Node, index: int, origin: Path) -> np.ndarray:
    """The node's local transform (matrix or TRS), checked: finite and invertible."""

    def fail(problem: str) -> InputError:
        return InputError(f"node {index}: {problem}", origin)

    if node.matrix is not None:
        values = _numbers(node.matrix, 16)
        if values is None:
            raise fail("matrix must be 16 finite numbers")
        matrix = values.reshape(4, 4).T  # glTF stores column-major
    else:
        parts = {}
        for name, count, default in (
            ("translation", 3, (0, 0, 0)),
            ("rotation", 4, (0, 0, 0, 1)),
            ("scale", 3, (1, 1, 1)),
        ):
            value = getattr(node, name)
            parts[name] = _numbers(default if value is None else value, count)
            if parts[name] is None:
                raise fail(f"{name} must be {count} finite numbers")
        x, y, z, w = parts["rotation"] / max(np.linalg.norm(parts["rotation"]), 1e-30)
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        matrix = np.eye(4)
        matrix[:3, :3] = rotation * parts["scale"]
        matrix[:3, 3] = parts["translation"]
    if abs(np.linalg.det(matrix[:3, :3])) < 1e-30:
        raise fail("transform is singular (a zero scale?)")
    return matrix


def read_gltf_file(path: Path) -> tuple[pygltflib.GLTF2, bytes | None]:
    """Parse a .glb or .gltf file (checked by :func:`~extrutool.fileio.readable_file`)."""
    return parse_gltf_bytes(readable_file(path).read_bytes(), path)


def _check_object_count(document: object, path: Path) -> None:
    """Count the JSON's objects and arrays (fast) before pygltflib builds a dataclass of each
    (slow: a few megabytes of empty nodes would take it hours)."""
    allowed = limits.current().gltf_objects
    pending, seen = [document], 0
    while pending:
        value = pending.pop()
        if isinstance(value, dict):
            pending.extend(value.values())
        elif isinstance(value, list):
            pending.extend(value)
        else:
            continue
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
    try:
        if data[:4] == b"glTF":
            if len(data) < 12 or struct.unpack_from("<I", data, 8)[0] != len(data):
                raise ValueError("GLB header length does not match the file size")
            _check_glb_chunks(data)
            _check_object_count(json.loads(data[20 : 20 + struct.unpack_from("<I", data, 12)[0]]), path)
            gltf = pygltflib.GLTF2.load_from_bytes(data)
            blob = gltf.binary_blob()
        else:
            _check_object_count(json.loads(data.decode("utf-8")), path)
            gltf, blob = pygltflib.GLTF2.from_json(data.decode("utf-8")), None
    except (ValueError, UnicodeDecodeError, KeyError, TypeError, AttributeError, struct.error) as error:
        detail = (
            misnamed(path, ("a binary glTF asset (.glb)",))
            or f" ({str(error).splitlines()[0][:160] or type(error).__name__})"
        )
        raise InputError(f"not a valid glTF file{detail}", path) from None
    check_document_types(gltf, path)
    return gltf, blob


def scene_nodes(reader: GltfReader):
    """(index, node, world matrix) of every node of the default scene, depth first; checks the
    hierarchy (no node twice, at most 64 levels) and every transform."""
    gltf, origin = reader.gltf, reader.origin
    visited: set[int] = set()
    stack = []
    scene_index = gltf.scene if gltf.scene is not None else 0
    if gltf.scenes:
        roots = reader.item(gltf.scenes, scene_index, "scene").nodes or []
        stack = [(root, np.eye(4), 0) for root in reversed(roots)]
    while stack:
        node_index, parent, depth = stack.pop()
        if depth > 64:
            raise InputError("node hierarchy is deeper than 64 levels", origin)
        node = reader.item(gltf.nodes, node_index, "node")
        if node_index in visited:  # glTF nodes have one parent; a repeat is a cycle or a DAG bomb
            raise InputError(f"node {node_index} appears more than once in the scene's hierarchy", origin)
        visited.add(node_index)
        matrix = parent @ _node_matrix(node, node_index, origin)
        yield node_index, node, matrix
        stack.extend((child, matrix, depth + 1) for child in reversed(node.children or []))


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read a .glb or .gltf into world-space primitives, with extrusion materials resolved."""
    p = readable_file(path)
    gltf, blob = read_gltf_file(p)
    if not gltf.asset or not str(gltf.asset.version).startswith("2."):
        raise InputError("not a glTF 2.0 asset (asset.version must be 2.x)", p)
    unsupported = sorted(set(gltf.extensionsRequired or []) - SUPPORTED_REQUIRED_EXTENSIONS)
    if unsupported:
        raise InputError(f"asset requires unsupported extension(s): {', '.join(unsupported)}", p)
    reader = GltfReader(gltf, p, blob)
    primitives: list[Primitive] = []
    materials: dict[int, tuple] = {}

    def resolve_material(index: int | None) -> tuple:
        if index not in materials:
            if index is None:
                materials[index] = (DEFAULT_BASE_COLOR, None, None, False)
            else:
                material = reader.item(gltf.materials, index, "material")
                pbr = material.pbrMetallicRoughness
                factor = pbr.baseColorFactor if pbr and pbr.baseColorFactor is not None else (1.0, 1.0, 1.0, 1.0)
                checked = _numbers(factor, 4)
                if checked is None or not ((checked >= 0) & (checked <= 1)).all():
                    raise InputError(f"material {index}: baseColorFactor must be 4 numbers in [0, 1]", p)
                color = tuple(float(c) for c in checked)
                parsed = material_from_extras(material.extras, p, material.name or f"#{index}")
                pixels = None
                extrusion = None
                if parsed is not None:
                    extrusion, texture_index = parsed
                    pixels = reader.texture_pixels(texture_index)
                    if extrusion.map_region is not None:  # a tile of an atlas
                        x, y, w, h = extrusion.map_region
                        if x + w > pixels.shape[1] or y + h > pixels.shape[0]:
                            raise InputError(
                                f"material {material.name!r}: mapRegion {list(extrusion.map_region)} lies outside "
                                f"the {pixels.shape[1]}x{pixels.shape[0]} extrusion map",
                                p,
                            )
                        pixels = pixels[y : y + h, x : x + w]
                    if pixels.shape[2] != 4:
                        raise InputError(f"material {material.name!r}: extrusion map must be RGBA", p)
                    if (pixels.shape[1], pixels.shape[0]) != extrusion.map_size:
                        raise InputError(
                            f"material {material.name!r}: extrusion map is {pixels.shape[1]}x{pixels.shape[0]}, "
                            f"extras say {extrusion.map_size[0]}x{extrusion.map_size[1]}",
                            p,
                        )
                materials[index] = (color, extrusion, pixels, bool(material.doubleSided))
        return materials[index]

    drawn = [reader.item(gltf.meshes, node.mesh, "mesh") for _, node, _ in scene_nodes(reader) if node.mesh is not None]
    _check_triangle_budget(reader, [primitive for mesh in drawn for primitive in mesh.primitives])
    cameras: dict[str, Camera] = {}
    camera_problems: dict[str, str] = {}
    for node_index, node, matrix in scene_nodes(reader):
        if node.camera is not None:
            name, view = _node_camera(reader, node, node_index, matrix)
            if name not in cameras and name not in camera_problems:
                if isinstance(view, Camera):
                    cameras[name] = view
                else:
                    camera_problems[name] = view
        if node.mesh is not None:
            mesh = reader.item(gltf.meshes, node.mesh, "mesh")
            for number, primitive in enumerate(mesh.primitives):
                if primitive.mode not in (None, 4):
                    continue  # points and lines have no surface to extrude
                color, extrusion, pixels, double_sided = resolve_material(primitive.material)
                built = _primitive_mesh(reader, primitive, extrusion, f"{mesh.name or node.mesh}/{number}")
                primitives.append(Primitive(built.transformed(matrix), color, extrusion, pixels, double_sided))
    if not primitives:
        raise InputError("asset has no triangle meshes to render", p)
    return Scene(tuple(primitives), cameras, camera_problems)


def _check_triangle_budget(reader: GltfReader, primitives: list[pygltflib.Primitive]) -> None:
    """Refuse, from the accessor counts the file declares and before decoding any, an asset of
    more triangles than the limit (each instance of a mesh counts)."""
    declared = 0
    for primitive in primitives:
        if primitive.mode not in (None, 4) or primitive.attributes is None:
            continue
        source = primitive.indices if primitive.indices is not None else primitive.attributes.POSITION
        if source is not None:
            declared += (reader.item(reader.gltf.accessors, source, "accessor").count or 0) // 3
    allowed = limits.current().triangles
    if declared > allowed:
        raise reader.fail(
            f"asset declares {declared:,} triangles, over the limit of {allowed:,} (raise it with --max-triangles)"
        )


def check_asset_input(reader: GltfReader) -> None:
    """The checks :func:`load_scene` makes, for commands that rewrite an asset (apply, unwrap),
    over everything they rewrite: every triangle primitive of every mesh decodes (accessors
    within their buffers, indices within the vertices, finite positions), the scene's node
    hierarchy is sound, every material's extrutool extras parse (a newer schema is refused
    rather than overwritten), and there is something to work on."""
    gltf = reader.gltf
    for index, material in enumerate(gltf.materials or []):
        material_from_extras(material.extras, reader.origin, material.name or f"#{index}")
    for _ in scene_nodes(reader):
        pass  # transforms and hierarchy (no cycles, no shared children)
    for index in range(len(gltf.images or [])):  # carried into the output: readable, within limits
        data = reader.image_bytes(index)
        # PNG and JPEG, the formats glTF's core allows, are checked; others (KTX2, WebP through
        # extensions) pass through as they are, never decoded here, bounded by the file limit.
        if data[:8] == b"\x89PNG\r\n\x1a\n" or data[:3] == b"\xff\xd8\xff":
            check_image_bytes(data, reader.origin, f"image {index}")
    _check_triangle_budget(reader, [primitive for mesh in gltf.meshes or [] for primitive in mesh.primitives])
    triangles = 0
    for index, mesh in enumerate(gltf.meshes or []):
        for number, primitive in enumerate(mesh.primitives):
            if primitive.mode in (None, 4):
                triangles += len(_primitive_mesh(reader, primitive, None, f"{mesh.name or index}/{number}").indices)
    if not triangles:
        raise reader.fail("asset has no triangles")


def _node_camera(
    reader: GltfReader, node: pygltflib.Node, node_index: int, matrix: np.ndarray
) -> tuple[str, Camera | str]:
    """A node's camera as (name, Camera), or (name, why it cannot be used). glTF cameras look
    down their local -Z with +Y up."""
    camera = reader.item(reader.gltf.cameras, node.camera, "camera")
    name = node.name or camera.name or f"camera-{node_index}"
    if camera.type != "perspective" or camera.perspective is None:
        return name, f"is {camera.type or 'untyped'}; previews look through perspective cameras only"
    perspective = camera.perspective
    yfov = _numbers([perspective.yfov], 1)
    if yfov is None or not 0.0 < float(yfov[0]) < math.pi:
        return name, f"has yfov {perspective.yfov!r}: it must be an angle between 0 and pi radians"
    eye = matrix[:3, 3]
    forward, up = -matrix[:3, 2], matrix[:3, 1]
    if not (np.linalg.norm(forward) > 0.0 and np.linalg.norm(np.cross(forward, up)) > 0.0):
        return name, "has a node transform that collapses its view direction"
    near = _numbers([perspective.znear], 1) if perspective.znear is not None else None
    far = _numbers([perspective.zfar], 1) if perspective.zfar is not None else None
    try:
        view = Camera(
            tuple(map(float, eye)),
            tuple(map(float, eye + forward / np.linalg.norm(forward))),
            tuple(map(float, up)),
            math.degrees(float(yfov[0])),
            near=float(near[0]) if near is not None and near[0] > 0 else None,
            far=float(far[0]) if far is not None and near is not None and far[0] > near[0] else None,
        )
    except UsageError as error:
        return name, f"cannot be used ({error})"
    return name, view


def _primitive_mesh(
    reader: GltfReader, primitive: pygltflib.Primitive, extrusion: ExtrusionMaterial | None, name: str
) -> SurfaceMesh:
    attributes = primitive.attributes
    if attributes is None or attributes.POSITION is None:
        raise reader.fail(f"primitive {name} has no POSITION")
    positions = reader.accessor(attributes.POSITION, ("VEC3",)).astype(np.float32)
    count = len(positions)
    if primitive.indices is not None:
        index_type = reader.item(reader.gltf.accessors, primitive.indices, "accessor").componentType
        if index_type not in (5121, 5123, 5125):
            raise reader.fail(f"primitive {name}: indices must be unsigned integers, not componentType {index_type}")
        indices = reader.accessor(primitive.indices, ("SCALAR",)).reshape(-1).astype(np.int64)
    else:
        indices = np.arange(count, dtype=np.int64)
    if len(indices) % 3 or (len(indices) and (indices.min() < 0 or indices.max() >= count)):
        raise reader.fail(f"primitive {name} has indices outside its {count} vertices")
    if not np.isfinite(positions).all():
        raise reader.fail(f"primitive {name} has NaN or infinite positions")
    tex_coord = extrusion.tex_coord if extrusion else 0
    uv_accessor = getattr(attributes, f"TEXCOORD_{tex_coord}", None)
    if uv_accessor is not None:
        uvs = reader.accessor(uv_accessor, ("VEC2",)).astype(np.float32)
    elif extrusion is not None:
        raise reader.fail(f"primitive {name} has no TEXCOORD_{tex_coord} for its extrusion material")
    else:
        uvs = np.zeros((count, 2), np.float32)
    normals = reader.accessor(attributes.NORMAL, ("VEC3",)) if attributes.NORMAL is not None else None
    if len(uvs) != count or (normals is not None and len(normals) != count):
        raise reader.fail(f"primitive {name} has attributes of different lengths")
    return surface_mesh(positions, indices.reshape(-1, 3), uvs, normals, name)
