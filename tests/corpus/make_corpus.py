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
from extrutool.core.images import encode_image, write_image
from extrutool.demo import builtin

HERE = Path(__file__).parent
GOOD, BAD, HOSTILE = HERE / "good", HERE / "bad", HERE / "hostile"


def png_chunks(
    width: int, height: int, *, bit_depth: int = 8, colour_type: int = 0, rows: bytes | None = None
) -> bytes:
    """A PNG whose header says what it is told, with valid CRCs (for hostile sizes)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    data = zlib.compress(rows if rows is not None else b"\x00" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


def png_data_size(width: int, height: int, colour_type: int) -> int:
    """What a non-interlaced 8-bit PNG's image data inflates to: per row a filter byte and the
    samples (written from the PNG specification, not from extrutool's reader)."""
    samples = {0: 1, 2: 3, 4: 2, 6: 4}[colour_type]
    return height * (1 + width * samples)


def png_bomb(
    inflated: int,
    width: int = 1,
    height: int = 1,
    colour_type: int = 0,
    *,
    bit_depth: int = 8,
    interlaced: bool = False,
) -> bytes:
    """A ``width`` x ``height`` PNG whose IDAT stream is a valid zlib stream of
    ``inflated`` zero bytes: a decompression bomb where that is more than the header declares
    (about 1 KB of file per MiB), and a valid all-zero image where it is exactly that. Made in
    milliseconds whatever its size: after a full flush a deflate compressor starts afresh, so
    each compressed MiB of zeros is the same bytes, and the Adler-32 of n zeros is
    (n mod 65521) << 16 | 1."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    mib, rest = divmod(inflated, 1 << 20)
    compressor = zlib.compressobj(9)
    head = compressor.flush(zlib.Z_FULL_FLUSH)  # the zlib header alone
    block = compressor.compress(bytes(1 << 20)) + compressor.flush(zlib.Z_FULL_FLUSH)
    assert compressor.compress(bytes(1 << 20)) + compressor.flush(zlib.Z_FULL_FLUSH) == block
    tail = compressor.compress(bytes(rest)) + compressor.flush(zlib.Z_FINISH)
    checksum = (inflated % 65521) << 16 | 1
    stream = head + block * mib + tail[:-4] + struct.pack(">I", checksum)
    header = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, int(interlaced))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")


def _glb_variant(source: Path, change: Callable[[pygltflib.GLTF2], None]) -> bytes:
    gltf = pygltflib.GLTF2().load(str(source))
    change(gltf)
    return b"".join(gltf.save_to_bytes())


def _require(extension: str) -> Callable[[pygltflib.GLTF2], None]:
    def change(gltf: pygltflib.GLTF2) -> None:
        gltf.extensionsUsed = [*(gltf.extensionsUsed or []), extension]
        gltf.extensionsRequired = [*(gltf.extensionsRequired or []), extension]

    return change


def _fake_draco(gltf: pygltflib.GLTF2) -> None:
    """A Draco primitive whose stream is the plain POSITION data: not a Draco stream at all."""
    primitive = gltf.meshes[0].primitives[0]
    view = gltf.accessors[primitive.attributes.POSITION].bufferView
    primitive.extensions = {"KHR_draco_mesh_compression": {"bufferView": view, "attributes": {"POSITION": 0}}}
    _require("KHR_draco_mesh_compression")(gltf)


def _lying_meshopt(gltf: pygltflib.GLTF2) -> None:
    """POSITION's bufferView claims to decode to 1000 vertices from the few bytes it holds."""
    accessor = gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION]
    view = gltf.bufferViews[accessor.bufferView]
    view.extensions = {
        "EXT_meshopt_compression": {
            "buffer": view.buffer,
            "byteOffset": view.byteOffset or 0,
            "byteLength": view.byteLength,
            "byteStride": 12,
            "count": 1000,
            "mode": "ATTRIBUTES",
        }
    }
    _require("EXT_meshopt_compression")(gltf)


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
            "draco.glb": _fake_draco,
            "meshopt.glb": _lying_meshopt,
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


def _as_gltf(glb: bytes, *, buffer_uri: str | None = None, image_uri: str | None = None) -> bytes:
    """The .glb as a .gltf: its binary chunk as a data URI (or ``buffer_uri``), and with
    ``image_uri`` the extrusion map's image moved out of the buffer to that URI."""
    gltf = pygltflib.GLTF2.load_from_bytes(glb)
    blob = gltf.binary_blob()
    gltf.buffers[0].uri = buffer_uri or "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    if image_uri is not None:
        texture = gltf.materials[0].extras["extrutool"]["extrusionMap"]["index"]
        image = gltf.images[gltf.textures[texture].source]
        image.bufferView, image.mimeType, image.uri = None, None, image_uri
    gltf._glb_data = None
    return json.dumps(json.loads(gltf.to_json()), indent=1).encode()


def _glb_with_map_image(glb: bytes, image: bytes) -> bytes:
    """The .glb with its extrusion map's image bytes replaced (lengths repacked)."""
    gltf = pygltflib.GLTF2.load_from_bytes(glb)
    texture = gltf.materials[0].extras["extrutool"]["extrusionMap"]["index"]
    target = gltf.images[gltf.textures[texture].source]
    blob = gltf.binary_blob()
    offset = len(blob) + (-len(blob) % 4)
    gltf.set_binary_blob(blob + b"\0" * (offset - len(blob)) + image)
    gltf.buffers[0].byteLength = offset + len(image)
    gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=len(image)))
    target.bufferView = len(gltf.bufferViews) - 1
    return b"".join(gltf.save_to_bytes())


def _jpeg_declaring(width: int, height: int) -> bytes:
    """An 8x8 JPEG whose frame header (SOF0) is rewritten to ``width`` x ``height``: the shape of
    a decompression bomb (a tiny file, a huge decode)."""
    data = bytearray(_image_file(np.zeros((8, 8, 1), np.uint8), ".jpg"))
    at = data.index(b"\xff\xc0")
    data[at + 5 : at + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def _exr_declaring(width: int, height: int) -> bytes:
    """A 1x1 OpenEXR whose dataWindow is rewritten to ``width`` x ``height``."""
    data = bytearray(_image_file(np.zeros((1, 1, 1), np.float32), ".exr"))
    for name in (b"dataWindow", b"displayWindow"):
        at = data.index(name + b"\0box2i\0") + len(name) + 7 + 4
        data[at : at + 16] = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    return bytes(data)


def _tiff_declaring(width: int, height: int) -> bytes:
    """A 1x1 TIFF whose ImageWidth and ImageLength tags are rewritten."""
    data = bytearray(_image_file(np.zeros((1, 1, 1), np.uint8), ".tif"))
    assert data[:4] == b"II*\0"
    ifd = struct.unpack_from("<I", data, 4)[0]
    for entry in range(struct.unpack_from("<H", data, ifd)[0]):
        at = ifd + 2 + 12 * entry
        tag = struct.unpack_from("<H", data, at)[0]
        if tag in (256, 257):
            value = width if tag == 256 else height
            data[at + 2 : at + 12] = struct.pack("<HII", 4, 1, value)  # LONG
    return bytes(data)


def _image_file(pixels: np.ndarray, suffix: str) -> bytes:
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"image{suffix}"
        encode_image(pixels, path)
        return path.read_bytes()


def _lying_chunk(glb: bytes) -> bytes:
    """The JSON chunk's length says more than the file holds (the header's total stays right)."""
    data = bytearray(glb)
    data[12:16] = struct.pack("<I", len(glb) * 4)
    return bytes(data)


def _edit_glb_json(glb: bytes, change: Callable[[dict], None]) -> bytes:
    """The .glb with its JSON edited as a dict (pygltflib re-packs some fields when it saves)."""
    json_length = struct.unpack_from("<I", glb, 12)[0]
    document = json.loads(glb[20 : 20 + json_length])
    change(document)
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + glb[20 + json_length :]
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def _view_past_buffer(document: dict) -> None:
    """The first bufferView (vertex positions) starts 4 bytes before the buffer's end."""
    document["bufferViews"][0]["byteOffset"] = document["buffers"][0]["byteLength"] - 4


def _billion_triangles(gltf: pygltflib.GLTF2) -> None:
    gltf.accessors[gltf.meshes[0].primitives[0].indices].count = 3_000_000_000


def _zeros_position(document: dict) -> None:
    """POSITION becomes 50 million vertices of zeros with no bufferView: memory from nothing."""
    position = document["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    accessor = document["accessors"][position]
    accessor.pop("bufferView")
    accessor.pop("byteOffset", None)
    accessor["count"] = 50_000_000


def _zeros_with_sparse(document: dict) -> None:
    """The same, with a sparse substitution, as glTF allows: still 3 GB of zeros."""
    _zeros_position(document)
    position = document["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    document["accessors"][position]["count"] = 250_000_000
    document["accessors"][position]["sparse"] = {
        "count": 1,
        "indices": {"bufferView": 0, "componentType": 5125},
        "values": {"bufferView": 0},
    }


def _sparse_without_values(document: dict) -> None:
    position = document["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    document["accessors"][position]["sparse"] = {"count": 1, "indices": {"bufferView": 0, "componentType": 5125}}


def _tiny_stride(document: dict) -> None:
    """A stride of one byte: every 12-byte position read from one byte further on."""
    document["bufferViews"][0]["byteStride"] = 1


def _many_views(document: dict) -> None:
    """600 views of the whole buffer: each one copied would make the file 600 times its size."""
    whole = {"buffer": 0, "byteOffset": 0, "byteLength": document["buffers"][0]["byteLength"]}
    document["bufferViews"] += [dict(whole) for _ in range(600)]


def _uri_with(buffer_uri: str) -> Callable[[dict], None]:
    def change(document: dict) -> None:
        document["buffers"][0]["uri"] = buffer_uri

    return change


def _fractional_count(document: dict) -> None:
    """The positions' count is 4.5 (pygltflib reads it as 4; the Khronos validator: TYPE_MISMATCH)."""
    document["accessors"][document["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"] = 4.5


def _nan_extras(document: dict) -> None:
    document["extras"] = {"weight": float("nan")}  # json.dumps writes NaN, which JSON has not


def _with_huge_number(glb: bytes) -> bytes:
    """The .glb with ``1e400`` (beyond a double: Python's parser reads it as infinity) in extras."""
    edited = _edit_glb_json(glb, lambda document: document.update(extras={"weight": "HUGE"}))
    json_length = struct.unpack_from("<I", edited, 12)[0]
    text = edited[20 : 20 + json_length].rstrip(b" ").replace(b'"HUGE"', b"1e400")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + edited[20 + json_length :]
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def _mesh_file_lies() -> dict[str, bytes]:
    """Mesh files whose own counts lie: a PLY header declaring a billion vertices over an empty
    body; an STL that is neither binary (its header's 1,000 triangles need 50,084 bytes) nor ASCII."""
    ply = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
        b"property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    stl = b"binary STL".ljust(80, b" ") + struct.pack("<I", 1000) + bytes(50)
    return {"lying-header.ply": ply, "not-an-stl.stl": stl}


def _obj_with_texture(good: dict[str, bytes]) -> dict[str, bytes]:
    """An OBJ whose MTL texture is a 171 KB PNG of 16000 x 11000 pixels (a real one: it decodes)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    width, height = 16000, 11000
    rows = (b"\0" * (width + 1)) * height
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(rows, 9))
        + chunk(b"IEND", b"")
    )
    obj = b"mtllib texture-bomb.mtl\nusemtl bomb\n" + good["quad.obj"]
    return {
        "texture-bomb.obj": obj,
        "texture-bomb.mtl": b"newmtl bomb\nmap_Kd texture-bomb.png\n",
        "texture-bomb.png": png,
    }


def hostile_inputs(good: dict[str, bytes]) -> dict[str, bytes]:
    """Files made to turn a reader against its machine: reads outside the asset's folder or off
    the network, and declared sizes that would exhaust memory."""
    import tempfile

    glb = good["quad.glb"]
    with tempfile.TemporaryDirectory() as folder:
        asset = Path(folder) / "quad.glb"
        asset.write_bytes(glb)
        lies = {
            "billion-triangles.glb": _glb_variant(asset, _billion_triangles),
            "view-past-buffer.glb": _edit_glb_json(glb, _view_past_buffer),
            "lying-accessor-count.glb": _glb_variant(asset, _lying_count),
        }
    return (
        lies
        | {
            "buffer-traversal.gltf": _as_gltf(glb, buffer_uri="../good/quad.glb"),
            "buffer-deep-traversal.gltf": _as_gltf(glb, buffer_uri="../../../../../../../../etc/passwd"),
            "buffer-absolute.gltf": _as_gltf(glb, buffer_uri="/etc/passwd"),
            "buffer-file-scheme.gltf": _as_gltf(glb, buffer_uri="file:///etc/passwd"),
            "buffer-http.gltf": _as_gltf(glb, buffer_uri="http://example.invalid/quad.bin"),
            "buffer-https.gltf": _as_gltf(glb, buffer_uri="https://example.invalid/quad.bin"),
            "buffer-unc.gltf": _as_gltf(glb, buffer_uri="//example.invalid/share/quad.bin"),
            "buffer-drive.gltf": _as_gltf(glb, buffer_uri="C:\\Windows\\quad.bin"),
            "buffer-encoded-traversal.gltf": _as_gltf(glb, buffer_uri="%2e%2e/good/quad.glb"),
            "image-traversal.gltf": _as_gltf(glb, image_uri="../good/map.png"),
            "image-ftp.gltf": _as_gltf(glb, image_uri="ftp://example.invalid/map.png"),
            "image-symlink-escape.gltf": _as_gltf(glb, image_uri="escape.png"),
            "huge-map-image.glb": _glb_with_map_image(glb, png_chunks(100_000, 100_000, colour_type=6)),
            "huge-map-jpeg.glb": _glb_with_map_image(glb, _jpeg_declaring(60_000, 60_000)),
            "huge-declared.jpg": _jpeg_declaring(60_000, 60_000),
            "huge-declared.exr": _exr_declaring(100_000, 100_000),
            "huge-declared.tif": _tiff_declaring(100_000, 100_000),
            "lying-chunk-length.glb": _lying_chunk(glb),
            "zeros-position.glb": _edit_glb_json(glb, _zeros_position),
            "zeros-with-sparse.glb": _edit_glb_json(glb, _zeros_with_sparse),
            "sparse-without-values.glb": _edit_glb_json(glb, _sparse_without_values),
            "tiny-stride.glb": _edit_glb_json(glb, _tiny_stride),
            "many-views.glb": _edit_glb_json(glb, _many_views),
            "buffer-nul.gltf": _as_gltf(glb, buffer_uri="quad%00.bin"),
            "buffer-long-uri.gltf": _as_gltf(glb, buffer_uri="a/" * 3000 + "quad.bin"),
            "many-nodes.gltf": json.dumps({"asset": {"version": "2.0"}, "nodes": [{}] * 150_000}).encode(),
            "png-bomb.png": png_bomb(16 << 20),
            # The bomb as the map, of the map's own size: the reader has every reason to decode it.
            "bomb-map.glb": _glb_with_map_image(glb, png_bomb(16 << 20, 64, 64, colour_type=6)),
            "fractional-count.glb": _edit_glb_json(glb, _fractional_count),
            "nan-extras.glb": _edit_glb_json(glb, _nan_extras),
            "huge-number.glb": _with_huge_number(glb),
        }
        | _mesh_file_lies()
        | _obj_with_texture(good)
    )


#: Symbolic links in the hostile corpus: name -> where it points (out of its folder).
HOSTILE_LINKS = {"escape.png": "../good/map.png"}


def write(folder: Path, files: dict[str, bytes], links: dict[str, str] | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    for name, target in (links or {}).items():
        link = folder / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(target)


if __name__ == "__main__":
    good = good_inputs()
    write(GOOD, good)
    write(BAD, bad_inputs(good))
    write(HOSTILE, hostile_inputs(good), HOSTILE_LINKS)
    print(f"wrote {len(good)} good and {len(bad_inputs(good))} bad inputs under {HERE}")  # noqa: T201
