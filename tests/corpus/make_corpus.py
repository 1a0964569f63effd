"""Writes the bad-input corpus (tests/corpus/bad/) and the good inputs the commands need beside
it (tests/corpus/good/). Deterministic: tests/test_bad_input.py checks that the committed files
are what this makes. Rerun after changing it:

    python -m tests.corpus.make_corpus
"""

from __future__ import annotations

import base64
import json
import struct
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pygltflib

import extrutool
from extrutool import builtin
from extrutool.images import encode_image, write_image

HERE = Path(__file__).parent
GOOD, BAD = HERE / "good", HERE / "bad"


def png_chunks(
    width: int, height: int, *, bit_depth: int = 8, colour_type: int = 0, rows: bytes | None = None
) -> bytes:
    """A PNG whose header says what it is told, with valid CRCs (for hostile sizes)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    data = zlib.compress(rows if rows is not None else b"\x00" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


def _glb_variant(source: Path, change: Callable[[pygltflib.GLTF2], None]) -> bytes:
    gltf = pygltflib.GLTF2().load(str(source))
    change(gltf)
    return b"".join(gltf.save_to_bytes())


def _require(extension: str) -> Callable[[pygltflib.GLTF2], None]:
    def change(gltf: pygltflib.GLTF2) -> None:
        gltf.extensionsUsed = [*(gltf.extensionsUsed or []), extension]
        gltf.extensionsRequired = [*(gltf.extensionsRequired or []), extension]

    return change


def _extras(update: Callable[[dict], None]) -> Callable[[pygltflib.GLTF2], None]:
    def change(gltf: pygltflib.GLTF2) -> None:
        update(gltf.materials[0].extras["extrutool"])

    return change


def _index_beyond_vertices(gltf: pygltflib.GLTF2) -> None:
    """Index values past the vertex count: a new index accessor reading 0, 1, 999."""
    blob = gltf.binary_blob()
    extra = np.array([0, 1, 999], np.uint32).tobytes()
    offset = len(blob)
    gltf.set_binary_blob(blob + extra)
    gltf.buffers[0].byteLength = offset + len(extra)
    gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=len(extra)))
    gltf.accessors.append(
        pygltflib.Accessor(bufferView=len(gltf.bufferViews) - 1, componentType=5125, count=3, type="SCALAR")
    )
    gltf.meshes[0].primitives[0].indices = len(gltf.accessors) - 1


def _nan_positions(gltf: pygltflib.GLTF2) -> None:
    accessor = gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION]
    view = gltf.bufferViews[accessor.bufferView]
    blob = bytearray(gltf.binary_blob())
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    blob[start : start + 4] = struct.pack("<f", float("nan"))
    gltf.set_binary_blob(bytes(blob))


def _lying_count(gltf: pygltflib.GLTF2) -> None:
    gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].count = 10**9


def _no_meshes(gltf: pygltflib.GLTF2) -> None:
    gltf.nodes[0].mesh = None
    gltf.meshes = []


def _shared_child_graph(gltf: pygltflib.GLTF2) -> None:
    """41 nodes, each listing the next one twice: 2**40 paths if a reader follows them all."""
    first = len(gltf.nodes)
    gltf.nodes += [pygltflib.Node(children=[first + i + 1, first + i + 1]) for i in range(40)]
    gltf.nodes.append(pygltflib.Node(mesh=0))
    gltf.scenes[0].nodes = [first]


def _bad_map_data_uri(gltf: pygltflib.GLTF2) -> None:
    """The extrusion map's image as a data URI that is not base64."""
    texture = gltf.materials[0].extras["extrutool"]["extrusionMap"]["index"]
    image = gltf.images[gltf.textures[texture].source]
    image.bufferView, image.uri = None, "data:image/png;base64,@@@" + base64.b64encode(b"x").decode()


def _png_of(pixels: np.ndarray) -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "image.png"
        encode_image(pixels, path)
        return path.read_bytes()


def _five_channels() -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "five.tif"
        encode_image(np.ones((4, 4, 5), np.float32), path)
        return path.read_bytes()


def good_inputs() -> dict[str, bytes]:
    """The valid inputs: a shape, its map, a quad as OBJ and as an extruded .glb."""
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        scratch = Path(folder)
        write_image(builtin.shape_sheet_image(64), scratch / "shape.png")
        extrutool.save_map(extrutool.bake(scratch / "shape.png"), scratch / "map.png")
        builtin.write_obj(builtin.quad(), scratch / "quad.obj")
        extrutool.save_asset(
            extrutool.apply(scratch / "quad.obj", scratch / "map.png", depth=0.05), scratch / "quad.glb"
        )
        return {p.name: p.read_bytes() for p in sorted(scratch.iterdir())}


def bad_inputs(good: dict[str, bytes]) -> dict[str, bytes]:
    """Every bad input by file name (the name says what is wrong with it)."""
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        asset = Path(folder) / "quad.glb"
        asset.write_bytes(good["quad.glb"])
        shape = good["shape.png"]
        grey_alpha = png_chunks(4, 4, colour_type=4, rows=b"".join(b"\x00" + b"\xff\xff" * 4 for _ in range(4)))
        glb = {
            "draco.glb": _require("KHR_draco_mesh_compression"),
            "meshopt.glb": _require("EXT_meshopt_compression"),
            "unknown-required-extension.glb": _require("EXT_from_the_future"),
            "future-schema.glb": _extras(lambda extras: extras.update(version=7)),
            "wrong-schema.glb": _extras(lambda extras: extras.update(depth="deep")),
            "schema-not-an-object.glb": lambda g: g.materials[0].extras.update(extrutool=[1, 2, 3]),
            "negative-depth.glb": _extras(lambda extras: extras.update(depth=-1.0)),
            "index-out-of-range.glb": _index_beyond_vertices,
            "accessor-out-of-range.glb": lambda g: setattr(g.meshes[0].primitives[0], "indices", 999),
            "nan-position.glb": _nan_positions,
            "lying-accessor-count.glb": _lying_count,
            "no-meshes.glb": _no_meshes,
            "zero-scale.glb": lambda g: setattr(g.nodes[0], "scale", [0.0, 1.0, 1.0]),
            "short-matrix.glb": lambda g: setattr(g.nodes[0], "matrix", [1.0, 0.0, 0.0]),
            "bad-color.glb": lambda g: setattr(g.materials[0].pbrMetallicRoughness, "baseColorFactor", [1.0, 1.0]),
            "shared-child.glb": _shared_child_graph,
            "float-indices.glb": lambda g: setattr(
                g.accessors[g.meshes[0].primitives[0].indices], "componentType", 5126
            ),
            "bad-data-uri.glb": _bad_map_data_uri,
        }
        files = {name: _glb_variant(asset, change) for name, change in glb.items()}
    return files | {
        "empty.png": b"",
        "empty.glb": b"",
        "empty.obj": b"",
        "truncated.png": shape[:200],
        "truncated.glb": good["quad.glb"][: len(good["quad.glb"]) // 2],
        "text-named.png": b"this is not an image\n",
        "png-named.glb": shape,
        "glb-named.png": good["quad.glb"],
        "png-named.obj": shape,
        "binary-junk.obj": b"\x00\x01 not a mesh \xff" * 10,
        "zero-width.png": png_chunks(0, 16),
        "huge-declared.png": png_chunks(100_000, 100_000),
        "grey-alpha.png": grey_alpha,
        "rgba-not-a-map.png": _png_of(np.zeros((8, 8, 4), np.uint8)),
        "rgb-not-a-map.png": png_chunks(4, 4, colour_type=2, rows=b"".join(b"\x00" + b"\x80" * 12 for _ in range(4))),
        "all-black.png": png_chunks(8, 8, rows=b"\x00" * (9 * 8)),
        "no-faces.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
        "no-uvs.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        "nan-vertex.obj": b"v 0 0 0\nv nan 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
        "infinite-vertex.obj": b"v 0 0 0\nv inf 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
        "index-out-of-range.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 9/3\n",
        "five-channels.tif": _five_channels(),
        "not-json.json": b"{ nope",
        "cameras-not-views.json": json.dumps({"front": [1, 2, 3]}).encode(),
    }


def write(folder: Path, files: dict[str, bytes]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)


if __name__ == "__main__":
    good = good_inputs()
    write(GOOD, good)
    write(BAD, bad_inputs(good))
    print(f"wrote {len(good)} good and {len(bad_inputs(good))} bad inputs under {HERE}")  # noqa: T201
