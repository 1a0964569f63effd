"""Valid inputs the fuzzers start from, built in code so that together they use every feature the
readers parse: a map with every metadata key (8- and 16-bit), a glTF with a sparse accessor, an
accessor made only of sparse values, textures with samplers and KHR_texture_transform, two UV
sets, vertex colours, tangents, morph targets, a camera, nested and matrix transforms, an
extruded material (schema 3, floor, chart map, digests) beside a plain one, the extruded asset
``apply`` writes (fallback textures), Draco and meshopt (EXT and KHR) primitives, and OBJ files
with an MTL, diffuse colours and a texture.

A case is a mapping of file name to bytes; its first file is the one the reader is given, the
others lie beside it (an OBJ's MTL and texture).
"""

from __future__ import annotations

import base64
import functools
import json
from pathlib import Path

import numpy as np

from ..formats import glb_document, png_image

Case = dict[str, bytes]

CORPUS = Path(__file__).resolve().parent.parent / "corpus"

MAP_KEYS = {
    "extrutool:version": "1",
    "extrutool:maxDistance": "8.0",
    "extrutool:tileable": "true",
    "extrutool:distanceMethod": "4sed",
    "extrutool:size": "16x16",
    "extrutool:inverted": "true",
}
MAP_SIDE = 16


def _map_pixels(side: int, top: int) -> np.ndarray:
    """RGBA levels of a plausible map: a square shape (A), distance ramping away from it (B),
    gradient pointing outward (R, G)."""
    y, x = np.mgrid[0:side, 0:side].astype(np.float64)
    dx, dy = x - side / 2 + 0.5, y - side / 2 + 0.5
    distance = np.maximum(np.maximum(np.abs(dx), np.abs(dy)) - side / 4, 0.0)
    length = np.maximum(np.hypot(dx, dy), 1e-9)
    rgba = np.stack([dx / length * 0.5 + 0.5, dy / length * 0.5 + 0.5, np.minimum(distance / 8.0, 1.0), distance == 0])
    return np.rint(np.moveaxis(rgba, 0, -1) * top)


def map_png(bits: int = 8, text: dict[str, str] | None = None) -> bytes:
    levels = _map_pixels(MAP_SIDE, (1 << bits) - 1)
    data = levels.astype(">u2" if bits == 16 else np.uint8).tobytes()
    return png_image(data, MAP_SIDE, MAP_SIDE, 6, bits, MAP_KEYS if text is None else text)


def _rgba(side: int, seed: int, opaque: bool = False) -> np.ndarray:
    pixels = np.random.default_rng(seed).integers(0, 256, (side, side, 4), dtype=np.uint8)
    if opaque:
        pixels[..., 3] = 255
    return pixels


def _png_of(pixels: np.ndarray) -> bytes:
    height, width, channels = pixels.shape
    return png_image(pixels.tobytes(), width, height, {1: 0, 2: 4, 3: 2, 4: 6}[channels])


@functools.cache
def map_seeds() -> tuple[Case, ...]:
    """Maps carrying every metadata key: 8-bit, 16-bit, and the committed map (OpenImageIO's
    own writer: its eXIf and oFFs chunks, its key order)."""
    return (
        {"input.png": map_png(8)},
        {"input.png": map_png(16)},
        {"input.png": (CORPUS / "good" / "map.png").read_bytes()},
    )


@functools.cache
def image_seeds() -> tuple[Case, ...]:
    grey = np.random.default_rng(3).integers(0, 256, (8, 8, 1), dtype=np.uint8)
    return (
        {"input.png": (CORPUS / "good" / "shape.png").read_bytes()},
        {"input.png": _png_of(_rgba(8, 1))},
        {"input.png": _png_of(grey)},
        {"input.png": map_png(16)},
    )


class _Blob:
    """A GLB binary chunk being filled: each addition its own 4-byte aligned bufferView."""

    def __init__(self, document: dict) -> None:
        self.document, self.data = document, bytearray()
        document.setdefault("bufferViews", [])

    def view(self, data: bytes, target: int | None = None, buffer: int = 0) -> int:
        self.data.extend(b"\0" * (-len(self.data) % 4))
        view = {"buffer": buffer, "byteOffset": len(self.data), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.document["bufferViews"].append(view)
        self.data.extend(data)
        return len(self.document["bufferViews"]) - 1

    def accessor(self, values: np.ndarray, kind: str, *, target: int | None = 34962, bounds: bool = False) -> int:
        component = {np.dtype(np.float32): 5126, np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125}[values.dtype]
        rows = values.reshape(len(values), -1)
        accessor = {
            "bufferView": self.view(np.ascontiguousarray(values).tobytes(), target),
            "componentType": component,
            "count": len(values),
            "type": kind,
        }
        if bounds:
            accessor["min"], accessor["max"] = rows.min(axis=0).tolist(), rows.max(axis=0).tolist()
        self.document.setdefault("accessors", []).append(accessor)
        return len(self.document["accessors"]) - 1

    def image(self, png: bytes, name: str) -> int:
        images = self.document.setdefault("images", [])
        images.append({"bufferView": self.view(png), "mimeType": "image/png", "name": name})
        return len(images) - 1


def _grid(columns: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A flat grid of quads in z = 0 with UVs across it: positions, uint16 triangles, uvs."""
    u, v = np.meshgrid(np.linspace(0, 1, columns + 1), np.linspace(0, 1, columns + 1))
    positions = np.column_stack([u.ravel() - 0.5, v.ravel() - 0.5, np.zeros(u.size)]).astype(np.float32)
    uvs = np.column_stack([u.ravel(), 1.0 - v.ravel()]).astype(np.float32)
    faces = []
    for row in range(columns):
        for column in range(columns):
            a = row * (columns + 1) + column
            faces += [[a, a + 1, a + columns + 2], [a, a + columns + 2, a + columns + 1]]
    return positions, np.asarray(faces, np.uint16), uvs


def _texel_digest(pixels: np.ndarray) -> str:
    from extrutool.gltf.identity import texel_digest

    return texel_digest(pixels)


@functools.cache
def feature_glb() -> bytes:
    """One asset with every feature a glTF reader here parses (see the module's docstring)."""
    document: dict = {"asset": {"version": "2.0", "generator": "extrutool fuzz seed"}, "scene": 0}
    blob = _Blob(document)
    positions, faces, uvs = _grid()
    count = len(positions)
    position = blob.accessor(positions, "VEC3", bounds=True)
    # A sparse substitution on top of the dense positions (the same value: the shape stays valid).
    sparse_index = blob.view(np.array([4, 7], np.uint16).tobytes())
    sparse_value = blob.view(positions[[4, 7]].tobytes())
    document["accessors"][position]["sparse"] = {
        "count": 2,
        "indices": {"bufferView": sparse_index, "byteOffset": 0, "componentType": 5123},
        "values": {"bufferView": sparse_value, "byteOffset": 0},
    }
    normal = blob.accessor(np.tile(np.float32([0, 0, 1]), (count, 1)), "VEC3")
    tangent = blob.accessor(np.tile(np.float32([1, 0, 0, 1]), (count, 1)), "VEC4")
    uv0 = blob.accessor(uvs, "VEC2")
    # TEXCOORD_1 made of sparse values alone: zeros, with four of them given.
    corners = np.array([0, 3, 12, 15], np.uint32)
    document["accessors"].append(
        {
            "componentType": 5126,
            "count": count,
            "type": "VEC2",
            "sparse": {
                "count": 4,
                "indices": {"bufferView": blob.view(corners.tobytes()), "componentType": 5125},
                "values": {"bufferView": blob.view(uvs[corners].tobytes())},
            },
        }
    )
    uv1 = len(document["accessors"]) - 1
    colour = blob.accessor(np.random.default_rng(5).random((count, 4)).astype(np.float32), "VEC4")
    morph = blob.accessor(np.tile(np.float32([0, 0, 0.1]), (count, 1)), "VEC3", bounds=True)
    indices = blob.accessor(faces.reshape(-1), "SCALAR", target=34963)

    map_pixels = _map_pixels(MAP_SIDE, 255).astype(np.uint8)
    chart_pixels = _rgba(MAP_SIDE, 7, opaque=True)
    colour_pixels = _rgba(8, 9)
    images = [
        blob.image(_png_of(map_pixels), "extrusion map"),
        blob.image(_png_of(chart_pixels), "chart map"),
        blob.image(_png_of(colour_pixels), "paint"),
    ]
    document["samplers"] = [
        {"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071},
        {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 33648},
    ]
    document["textures"] = [
        {"source": images[0], "sampler": 0, "name": "extrusion map"},
        {"source": images[1], "sampler": 0, "name": "chart map"},
        {"source": images[2], "sampler": 1, "name": "paint"},
    ]
    transform = {"KHR_texture_transform": {"offset": [0.1, 0.2], "rotation": 0.3, "scale": [2.0, 0.5], "texCoord": 1}}
    document["materials"] = [
        {
            "name": "extruded",
            "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0], "metallicFactor": 0.0},
            "extras": {
                "extrutool": {
                    "version": 3,
                    "extrusionMap": {"index": 0, "texCoord": 0, "digest": _texel_digest(map_pixels)},
                    "chartMap": {"index": 1, "digest": _texel_digest(chart_pixels)},
                    "floor": True,
                    "depth": 0.05,
                    "maxDistance": 8.0,
                    "mapSize": [MAP_SIDE, MAP_SIDE],
                    "mapRegion": [0, 0, MAP_SIDE, MAP_SIDE],
                    "distanceMethod": "exact",
                    "tiles": [1.0, 1.0],
                    "tileable": False,
                    "maxSteps": 32,
                    "outward": 0.5,
                },
                "game": {"surface": "stone"},
            },
        },
        {
            "name": "painted",
            "pbrMetallicRoughness": {
                "baseColorTexture": {"index": 2, "texCoord": 0, "extensions": transform},
                "metallicRoughnessTexture": {"index": 2, "texCoord": 1},
            },
            "normalTexture": {"index": 2, "scale": 0.5},
            "occlusionTexture": {"index": 2, "strength": 0.7},
            "emissiveTexture": {"index": 2},
            "emissiveFactor": [0.1, 0.0, 0.0],
            "alphaMode": "MASK",
            "alphaCutoff": 0.4,
            "doubleSided": True,
        },
    ]
    attributes = {"POSITION": position, "NORMAL": normal, "TANGENT": tangent, "TEXCOORD_0": uv0, "TEXCOORD_1": uv1}
    document["meshes"] = [
        {
            "name": "grid",
            "primitives": [
                {"attributes": {**attributes, "COLOR_0": colour}, "indices": indices, "material": 0, "mode": 4},
                {"attributes": attributes, "indices": indices, "material": 1, "targets": [{"POSITION": morph}]},
            ],
            "weights": [0.5],
        }
    ]
    document["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01, "aspectRatio": 1.5}}]
    document["nodes"] = [
        {"name": "root", "children": [1, 2], "translation": [0.1, 0.0, 0.0], "rotation": [0, 0, 0.3826834, 0.9238795]},
        {"name": "grid", "mesh": 0, "matrix": [1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1, 0, 0, 0.5, 0, 1]},
        {"name": "eye", "camera": 0, "translation": [0.0, 0.0, 2.0]},
    ]
    document["scenes"] = [{"nodes": [0]}]
    document["extensionsUsed"] = ["KHR_texture_transform"]
    document["buffers"] = [{"byteLength": len(blob.data) + (-len(blob.data) % 4)}]
    return glb_document(document, bytes(blob.data))


@functools.cache
def sparse_glb() -> bytes:
    """A small asset whose every accessor is sparse, each substituting some of its elements:
    positions on a bufferView (uint8 indices), texture coordinates made of sparse values alone
    (uint32 indices), triangle indices (uint16). Small, so it parses fast."""
    document: dict = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}]}
    blob = _Blob(document)
    positions, faces, uvs = _grid(1)
    triangles = faces.reshape(-1).astype(np.uint16)
    substituted = {"positions": np.array([1, 2]), "uvs": np.array([0, 1, 3]), "indices": np.array([1, 4])}

    def without(values: np.ndarray, where: np.ndarray) -> np.ndarray:
        base = values.copy()
        base[where] = 0
        return base

    position = blob.accessor(without(positions, substituted["positions"]), "VEC3")
    uv = len(document["accessors"])
    document["accessors"].append({"componentType": 5126, "count": len(uvs), "type": "VEC2"})
    indices = blob.accessor(without(triangles, substituted["indices"]), "SCALAR", target=34963)
    for accessor, values, where, index_type, component in (
        (position, positions, substituted["positions"], np.uint8, 5121),
        (uv, uvs, substituted["uvs"], np.uint32, 5125),
        (indices, triangles, substituted["indices"], np.uint16, 5123),
    ):
        index_view = blob.view(where.astype(index_type).tobytes())
        document["accessors"][accessor]["sparse"] = {
            "count": len(where),
            "indices": {"bufferView": index_view, "byteOffset": 0, "componentType": component},
            "values": {"bufferView": blob.view(np.ascontiguousarray(values[where]).tobytes()), "byteOffset": 0},
        }
    document["accessors"][position].update(min=positions.min(axis=0).tolist(), max=positions.max(axis=0).tolist())
    document["meshes"] = [
        {"primitives": [{"attributes": {"POSITION": position, "TEXCOORD_0": uv}, "indices": indices}]}
    ]
    document["buffers"] = [{"byteLength": len(blob.data) + (-len(blob.data) % 4)}]
    return glb_document(document, bytes(blob.data))


def as_gltf(glb: bytes) -> bytes:
    """The .glb as a .gltf: its binary chunk becomes a base64 data URI."""
    from ..formats import glb_parts

    parts = glb_parts(glb)
    assert parts is not None
    document, blob = parts
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob or b"").decode()
    return json.dumps(document, separators=(",", ":")).encode()


def _mesh_document(positions: np.ndarray, faces: np.ndarray, uvs: np.ndarray) -> dict:
    return {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "grid", "translation": [0.0, 0.1, 0.0]}],
        "materials": [{"name": "plain", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.5, 0.9, 1.0]}}],
        "accessors": [
            {"componentType": 5126, "count": len(positions), "type": "VEC3"},
            {"componentType": 5126, "count": len(uvs), "type": "VEC2"},
            {"componentType": 5125, "count": faces.size, "type": "SCALAR"},
        ],
    }


@functools.cache
def draco_glb() -> bytes:
    """A grid compressed with KHR_draco_mesh_compression (DracoPy's encoder), its accessors
    holding no bufferView, as the extension has them."""
    import DracoPy

    positions, faces, uvs = _grid()
    stream = DracoPy.encode(positions.astype(np.float64), faces.astype(np.uint32), tex_coord=uvs.astype(np.float64))
    decoded = DracoPy.decode(stream)
    # Which Draco attribute id holds what: the encoder numbers them in its own order.
    ids = {np.asarray(entry["data"]).shape[1]: int(entry["unique_id"]) for entry in decoded.attributes}
    document = _mesh_document(positions, faces, uvs)
    blob = _Blob(document)
    view = blob.view(stream)
    document["meshes"] = [
        {
            "primitives": [
                {
                    "attributes": {"POSITION": 0, "TEXCOORD_0": 1},
                    "indices": 2,
                    "material": 0,
                    "extensions": {
                        "KHR_draco_mesh_compression": {
                            "bufferView": view,
                            "attributes": {"POSITION": ids[3], "TEXCOORD_0": ids[2]},
                        }
                    },
                }
            ]
        }
    ]
    document["accessors"][0].update(min=positions.min(axis=0).tolist(), max=positions.max(axis=0).tolist())
    document["extensionsUsed"] = document["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    document["buffers"] = [{"byteLength": len(blob.data) + (-len(blob.data) % 4)}]
    return glb_document(document, bytes(blob.data))


@functools.cache
def meshopt_glb(extension: str = "EXT_meshopt_compression") -> bytes:
    """A grid whose vertex and index bufferViews are meshopt-compressed (meshoptimizer's encoder)
    in buffer 0, their uncompressed home a fallback buffer 1 that holds no bytes."""
    import meshopt

    positions, faces, uvs = _grid()
    indices = faces.reshape(-1).astype(np.uint32)
    document = _mesh_document(positions, faces, uvs)
    document["accessors"][0].update(min=positions.min(axis=0).tolist(), max=positions.max(axis=0).tolist())
    compressed = bytearray()
    views = []
    for data, stride, count, mode, target in (
        (positions, 12, len(positions), "ATTRIBUTES", 34962),
        (uvs, 8, len(uvs), "ATTRIBUTES", 34962),
        (indices, 4, len(indices), "TRIANGLES", 34963),
    ):
        encoded = meshopt.encode_gltf_buffer(np.ascontiguousarray(data), mode)
        compressed.extend(b"\0" * (-len(compressed) % 4))
        spec = {"buffer": 0, "byteOffset": len(compressed), "byteLength": len(encoded), "byteStride": stride}
        spec.update(count=count, mode=mode)
        compressed.extend(encoded)
        offset = sum(view["byteLength"] for view in views)
        view = {"buffer": 1, "byteOffset": offset, "byteLength": count * stride, "target": target}
        view["extensions"] = {extension: spec}
        if mode == "ATTRIBUTES":
            view["byteStride"] = stride
        views.append(view)
    document["bufferViews"] = views
    for index, accessor in enumerate(document["accessors"]):
        accessor["bufferView"] = index
    document["meshes"] = [
        {"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}
    ]
    document["buffers"] = [
        {"byteLength": len(compressed) + (-len(compressed) % 4)},
        {"byteLength": sum(view["byteLength"] for view in views), "extensions": {extension: {"fallback": True}}},
    ]
    document["extensionsUsed"] = document["extensionsRequired"] = [extension]
    return glb_document(document, bytes(compressed))


@functools.cache
def gltf_seeds() -> tuple[Case, ...]:
    """The glTF seeds as .glb: every feature, ``apply``'s own extruded quad (schema 1, fallback
    textures with their marks), and sparse accessors everywhere."""
    return (
        {"input.glb": feature_glb()},
        {"input.glb": (CORPUS / "good" / "quad.glb").read_bytes()},
        {"input.glb": sparse_glb()},
    )


@functools.cache
def gltf_text_seeds() -> tuple[Case, ...]:
    return tuple({"input.gltf": as_gltf(case["input.glb"])} for case in gltf_seeds())


@functools.cache
def compressed_seeds() -> tuple[Case, ...]:
    return (
        {"input.glb": draco_glb()},
        {"input.glb": meshopt_glb("EXT_meshopt_compression")},
        {"input.glb": meshopt_glb("KHR_meshopt_compression")},
    )


OBJ = """# fuzz seed: two objects, two materials, one textured
mtllib material.mtl
o panel
v -0.5 -0.5 0
v 0.5 -0.5 0
v 0.5 0.5 0
v -0.5 0.5 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
usemtl painted
s off
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
o wall
v 1.0 -0.5 0
v 2.0 -0.5 0
v 2.0 0.5 0.2
vt 0 0
vt 1 0
vt 0.5 1
usemtl plain
f 5/5 6/6 7/7
"""
MTL = """newmtl painted
Ka 0.1 0.1 0.1
Kd 0.8 0.3 0.2
Ks 0.0 0.0 0.0
Ns 10
d 1.0
illum 2
map_Kd texture.png
newmtl plain
Kd 0.2 0.6 0.9
d 0.5
"""


@functools.cache
def obj_seeds() -> tuple[Case, ...]:
    """OBJ files: one with an MTL (diffuse colours, a PNG texture), and the corpus' bare quad."""
    return (
        {"input.obj": OBJ.encode(), "material.mtl": MTL.encode(), "texture.png": _png_of(_rgba(4, 11, opaque=True))},
        {"input.obj": (CORPUS / "good" / "quad.obj").read_bytes()},
    )
