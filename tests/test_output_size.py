"""Nothing bigger than it must be (issue 18): carried images keep their bytes and format, the
fallback textures go in only where a material uses them, ``apply --unwrap`` touches only the
targeted primitives, and what extrutool does not change keeps the input's own JSON."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from PIL import Image

import extrutool
from extrutool import __version__
from extrutool.commands.main import main
from extrutool.core.errors import ExtrutoolWarning
from extrutool.demo import builtin
from extrutool.gltf.document import load_document

from . import procedural
from .conftest import deliberately_invalid
from .glb import read_glb, write_glb

GENERATOR = f"extrutool {__version__}"


@pytest.fixture(scope="module")
def map_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("map") / "map.png"
    extrutool.save_map(extrutool.bake(builtin.shape_sheet_image(64)), path)
    return path


# --- assets written by hand: the JSON exactly as another tool would write it --------------------


def _glb_json(path: Path) -> dict:
    return read_glb(path)[0]


def _write_glb(path: Path, document: dict, blob: bytes) -> Path:
    """A .glb written with nothing but struct and json (no pygltflib defaults spelled out)."""
    blob += b"\0" * (-len(blob) % 4)
    return write_glb(path, {**document, "buffers": [{"byteLength": len(blob)}]}, blob)


def _png(color: tuple[int, int, int, int], size: int = 4) -> bytes:
    stream = io.BytesIO()
    Image.new("RGBA", (size, size), color).save(stream, format="PNG")
    return stream.getvalue()


def _jpeg(path: Path, size: int = 64) -> bytes:
    """A photo-like JPEG (gradients and noise), written by Pillow."""
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:size, 0:size] / size
    pixels = np.stack([200 * x, 200 * y, 100 + 80 * np.sin(9 * x * y)], axis=-1) + rng.normal(0, 8, (size, size, 3))
    Image.fromarray(pixels.clip(0, 255).astype(np.uint8)).save(path, format="JPEG", quality=85)
    return path.read_bytes()


class _Builder:
    """A glTF document (JSON and binary) of quads side by side, one primitive each."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.json: dict = {
            "asset": {"version": "2.0", "generator": "Blender I/O v4.2.0"},
            "scene": 0,
            "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "name": "panels", "extras": {"editor": {"locked": True}}}],
            "meshes": [{"name": "panels", "primitives": []}],
            "accessors": [],
            "bufferViews": [],
        }

    def view(self, data: bytes, target: int | None = None) -> int:
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.json["bufferViews"].append(view)
        self.blob.extend(data)
        return len(self.json["bufferViews"]) - 1

    def accessor(self, values: np.ndarray, kind: str, target: int, bounds: bool = False) -> int:
        component = 5126 if values.dtype == np.float32 else 5123
        accessor = {"bufferView": self.view(values.tobytes(), target), "componentType": component}
        accessor |= {"count": len(values), "type": kind}
        if bounds:
            accessor |= {"min": values.min(axis=0).tolist(), "max": values.max(axis=0).tolist()}
        self.json["accessors"].append(accessor)
        return len(self.json["accessors"]) - 1

    def quad(self, material: int | None, offset: float) -> None:
        corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32) + np.float32([offset, 0, 0])
        attributes = {
            "POSITION": self.accessor(corners.astype(np.float32), "VEC3", 34962, bounds=True),
            "NORMAL": self.accessor(np.tile(np.float32([0, 0, 1]), (4, 1)), "VEC3", 34962),
            "TEXCOORD_0": self.accessor(np.float32([[0, 1], [1, 1], [1, 0], [0, 0]]), "VEC2", 34962),
            "TANGENT": self.accessor(np.tile(np.float32([1, 0, 0, 1]), (4, 1)), "VEC4", 34962),
        }
        primitive = {"attributes": attributes, "indices": self.accessor(np.uint16([0, 1, 2, 0, 2, 3]), "SCALAR", 34963)}
        if material is not None:
            primitive["material"] = material
        self.json["meshes"][0]["primitives"].append(primitive)

    def image(self, data: bytes, mime: str) -> int:
        self.json.setdefault("images", []).append({"bufferView": self.view(data), "mimeType": mime})
        return len(self.json["images"]) - 1

    def write(self, path: Path) -> Path:
        return _write_glb(path, self.json, bytes(self.blob))


def _textured_asset(path: Path, own_normal_map: bool = True) -> Path:
    """Two quads: "own maps" with a base colour texture (and a normal map), "plain" with none.
    Written as an exporter writes it: defaults left out, a generator of its own."""
    builder = _Builder()
    builder.json["samplers"] = [{"magFilter": 9729}]
    builder.json["textures"] = [{"source": builder.image(_png((200, 40, 40, 255)), "image/png"), "sampler": 0}]
    own = {"name": "own maps", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}
    if own_normal_map:
        builder.json["textures"].append({"source": builder.image(_png((128, 128, 255, 255)), "image/png")})
        own["normalTexture"] = {"index": 1}
    builder.json["materials"] = [own, {"name": "plain", "pbrMetallicRoughness": {"roughnessFactor": 0.5}}]
    builder.quad(0, 0.0)
    builder.quad(1, 1.5)
    return builder.write(path)


def _unused(report: dict) -> set[str]:
    """The textures, images and samplers the validator finds unused."""
    messages = report["issues"]["messages"]
    pointers = {m["pointer"] for m in messages if m["code"] == "UNUSED_OBJECT"}
    return {p for p in pointers if p.split("/")[1] in ("textures", "images", "samplers")}


def _extras_textures(document: dict) -> set[str]:
    """The textures only extrutool's extras refer to (the extrusion and chart maps): the
    validator cannot see those references, so it calls them unused."""
    found = set()
    for material in document["materials"]:
        ours = material.get("extras", {}).get("extrutool", {})
        for key in ("extrusionMap", "chartMap"):
            if key in ours:
                found.add(f"/textures/{ours[key]['index']}")
    return found


# --- 1. carried images keep their bytes and format ------------------------------------------------


def _obj_with_texture(folder: Path, texture_name: str) -> Path:
    return procedural.obj_quad(folder / "crate.obj", "wood", f"Kd 1 1 1\nmap_Kd {texture_name}")


def test_an_obj_jpeg_texture_is_carried_byte_for_byte(tmp_path, map_file):
    """The MTL's JPEG goes into the .glb as the file's own bytes (it was decoded by trimesh and
    written again as a PNG several times its size); a name with a space is the file trimesh reads."""
    jpeg = _jpeg(tmp_path / "wood grain.jpg")
    obj = _obj_with_texture(tmp_path, "wood grain.jpg")
    out = tmp_path / "crate.glb"
    assert main(["apply", str(obj), "-m", str(map_file), "-o", str(out), "--depth", "0.02"]) == 0
    gltf = pygltflib.GLTF2().load(str(out))
    material = gltf.materials[0]
    image = gltf.images[gltf.textures[material.pbrMetallicRoughness.baseColorTexture.index].source]
    assert image.mimeType == "image/jpeg"
    view = gltf.bufferViews[image.bufferView]
    assert gltf.binary_blob()[view.byteOffset : view.byteOffset + view.byteLength] == jpeg
    # The extrusion map, the fallback normal map and a quad's geometry are all the rest.
    others = sum(gltf.bufferViews[i.bufferView].byteLength for i in gltf.images if i is not image)
    assert out.stat().st_size < len(jpeg) + others + 4096


def test_obj_materials_sharing_a_texture_share_one_image(tmp_path):
    jpeg = _jpeg(tmp_path / "atlas.jpg")
    obj = tmp_path / "two.obj"
    (tmp_path / "two.mtl").write_text("newmtl a\nmap_Kd atlas.jpg\nnewmtl b\nKd 1 0 0\nmap_Kd atlas.jpg\n")
    quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    obj.write_text(f"mtllib two.mtl\n{quad}o a\nusemtl a\nf 1/1 2/2 3/3\no b\nusemtl b\nf 1/1 3/3 4/4\n")
    document = load_document(obj)
    assert len(document.gltf.materials) == 2 and len(document.gltf.textures) == 2
    (image,) = document.gltf.images
    assert image.mimeType == "image/jpeg" and document.reader().image_bytes(0) == jpeg


def test_an_obj_texture_glTF_cannot_hold_is_converted_without_loss(tmp_path):
    """A BMP (no glTF image format) is still converted to PNG, with the same pixels."""
    pixels = np.random.default_rng(3).integers(0, 256, (16, 16, 3), dtype=np.uint8)
    Image.fromarray(pixels).save(tmp_path / "wood.bmp")
    document = load_document(_obj_with_texture(tmp_path, "wood.bmp"))
    (image,) = document.gltf.images
    assert image.mimeType == "image/png"
    decoded = np.asarray(Image.open(io.BytesIO(document.reader().image_bytes(0))).convert("RGB"))
    np.testing.assert_array_equal(decoded, pixels)


def test_an_obj_texture_is_checked_against_the_limits_under_the_name_trimesh_reads(tmp_path, map_file, capfd):
    """map_Kd "wood grain.jpg" is one file to trimesh; the header check looked at "grain.jpg".
    The limit lets the 64x64 map through, not the 128x128 texture."""
    _jpeg(tmp_path / "wood grain.jpg", size=128)
    obj = _obj_with_texture(tmp_path, "wood grain.jpg")
    out = tmp_path / "crate.glb"
    argv = ["apply", str(obj), "-m", str(map_file), "-o", str(out), "--depth", "0.02", "--max-image-pixels", "10000"]
    assert main(argv) == 1
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "texture 'wood grain.jpg'" in err[0] and "over the limit" in err[0], err
    assert not out.exists()


def test_ktx2_and_webp_images_pass_through_with_their_extensions(tmp_path, map_file):
    """Images beside a .gltf in formats extrutool never decodes keep their bytes, get their own
    mimeType (KTX2 has no other way to say what it is), and their textures keep the extension."""
    builder = _Builder()
    builder.quad(0, 0.0)
    webp = io.BytesIO()
    Image.new("RGB", (8, 8), (10, 200, 30)).save(webp, format="WEBP", lossless=True)
    files = {"base.png": _png((255, 255, 255, 255)), "base.ktx2": b"\xabKTX 20\xbb\r\n\x1a\n" + bytes(80)}
    files["base.webp"] = webp.getvalue()
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    builder.json["images"] = [{"uri": name} for name in files]
    builder.json["textures"] = [
        {"source": 0, "extensions": {"KHR_texture_basisu": {"source": 1}, "EXT_texture_webp": {"source": 2}}}
    ]
    builder.json["extensionsUsed"] = ["KHR_texture_basisu", "EXT_texture_webp"]
    builder.json["materials"] = [{"name": "tiles", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
    builder.json["buffers"] = [
        {
            "byteLength": len(builder.blob),
            "uri": "data:application/octet-stream;base64," + base64.b64encode(builder.blob).decode(),
        }
    ]
    source = tmp_path / "tiles.gltf"
    source.write_text(json.dumps(builder.json))
    out = deliberately_invalid(tmp_path / "tiles.glb")  # the KTX2 is a header only: the validator says so
    assert main(["apply", str(source), "-m", str(map_file), "-o", str(out), "--depth", "0.02"]) == 0
    gltf = pygltflib.GLTF2().load(str(out))
    blob = gltf.binary_blob()
    for image, (name, data) in zip(gltf.images, files.items(), strict=False):
        view = gltf.bufferViews[image.bufferView]
        assert blob[view.byteOffset : view.byteOffset + view.byteLength] == data, name
        assert image.mimeType == {"png": "image/png", "ktx2": "image/ktx2", "webp": "image/webp"}[name.split(".")[1]]
    written = _glb_json(out)
    assert written["textures"][0] == builder.json["textures"][0]
    assert {"KHR_texture_basisu", "EXT_texture_webp"} <= set(written["extensionsUsed"])


# --- 2. fallback textures only where a material uses them -----------------------------------------


def test_a_material_with_its_own_textures_gets_no_fallback_images(tmp_path, map_file, gltf_validator):
    """Both slots taken by the material's own textures: no shape mask, no shape normals, no
    sampler for them, and the validator finds nothing unused but the maps extras refer to."""
    source = _textured_asset(tmp_path / "own.glb")
    out = tmp_path / "own-extruded.glb"
    argv = ["apply", str(source), "-m", str(map_file), "-o", str(out), "--depth", "0.02", "--material", "own maps"]
    assert main(argv) == 0
    written = _glb_json(out)
    names = [image.get("name") for image in written["images"]]
    assert "shape mask" not in names and "shape normals" not in names
    used_samplers = {texture["sampler"] for texture in written["textures"] if "sampler" in texture}
    assert used_samplers == set(range(len(written["samplers"])))
    report = gltf_validator(out)
    assert _unused(report) == _extras_textures(written), report["issues"]["messages"]


def test_fallback_images_go_in_for_the_materials_that_use_them(tmp_path, map_file, gltf_validator):
    """ "own maps" keeps its base colour texture but has no normal map; "plain" has neither: the
    mask is there for "plain", the normal map for both, and nothing goes unused."""
    source = _textured_asset(tmp_path / "mixed.glb", own_normal_map=False)
    out = tmp_path / "mixed-extruded.glb"
    assert main(["apply", str(source), "-m", str(map_file), "-o", str(out), "--depth", "0.02"]) == 0
    written = _glb_json(out)
    own, plain = written["materials"]
    texture_name = {i: written["textures"][i].get("name") for i in range(len(written["textures"]))}
    assert own["pbrMetallicRoughness"]["baseColorTexture"]["index"] == 0
    assert texture_name[own["normalTexture"]["index"]] == "shape normals"
    assert texture_name[plain["pbrMetallicRoughness"]["baseColorTexture"]["index"]] == "shape mask"
    assert _unused(gltf_validator(out)) == _extras_textures(written)

    with pytest.warns(ExtrutoolWarning, match="keeps its base colour texture"):
        asset = extrutool.apply(source, map_file, depth=0.02, materials=["own maps"])
    only_own = pygltflib.GLTF2.load_from_bytes(extrutool.asset_to_glb(asset))
    assert [image.name for image in only_own.images if image.name in ("shape mask", "shape normals")] == [
        "shape normals"
    ]


# --- 3. apply --unwrap touches only the targeted primitives ----------------------------------------


def test_apply_unwrap_changes_only_the_targeted_primitives(tmp_path, map_file):
    source = procedural.rich_asset(tmp_path / "rich.glb")  # "painted" and "panel", a primitive each
    before = load_document(source)
    out = tmp_path / "rich-extruded.glb"
    argv = ["apply", str(source), "-m", str(map_file), "-o", str(out), "--depth", "0.02"]
    assert main([*argv, "--material", "panel", "--unwrap", "--charts", "off"]) == 0
    after = load_document(out)
    (old_painted, old_panel), (painted, panel) = before.gltf.meshes[0].primitives, after.gltf.meshes[0].primitives
    names = ("POSITION", "NORMAL", "TEXCOORD_0", "COLOR_0", "TEXCOORD_1", "TANGENT")
    have = [name for name in names if getattr(painted.attributes, name) is not None]
    assert have == [name for name in names if getattr(old_painted.attributes, name) is not None]
    for name in have:
        np.testing.assert_array_equal(
            after.read(getattr(painted.attributes, name)), before.read(getattr(old_painted.attributes, name))
        )
    np.testing.assert_array_equal(after.read(painted.indices), before.read(old_painted.indices))
    assert old_panel.attributes.TEXCOORD_1 is None and panel.attributes.TEXCOORD_1 is not None
    assert after.gltf.materials[1].extras["extrutool"]["extrusionMap"]["texCoord"] == 1

    # The library's apply does the same.
    asset = extrutool.apply(source, map_file, depth=0.02, materials=["panel"], unwrap=True, charts="off")
    first, second = asset.document.gltf.meshes[0].primitives
    assert first.attributes.TEXCOORD_1 is None and second.attributes.TEXCOORD_1 is not None


def test_the_unwrap_command_still_unwraps_every_primitive(tmp_path):
    source = procedural.rich_asset(tmp_path / "rich.glb")
    out = tmp_path / "rich-uv.glb"
    assert main(["unwrap", str(source), "-o", str(out)]) == 0
    assert all(p.attributes.TEXCOORD_1 is not None for p in load_document(out).gltf.meshes[0].primitives)


# --- 4. untouched objects keep their JSON; the generator is appended to -----------------------------


def test_untouched_objects_keep_their_json_and_the_generator_is_appended(tmp_path, map_file):
    source = _textured_asset(tmp_path / "exported.glb")
    given = _glb_json(source)
    out = tmp_path / "exported-extruded.glb"
    argv = ["apply", str(source), "-m", str(map_file), "-o", str(out), "--depth", "0.02", "--material", "plain"]
    assert main(argv) == 0
    written = _glb_json(out)
    assert written["materials"][0] == given["materials"][0]  # "own maps", untouched: no defaults spelled out
    assert "alphaMode" not in written["materials"][0] and "doubleSided" not in written["materials"][0]
    assert written["materials"][1] != given["materials"][1]  # "plain" was extruded
    assert written["materials"][1]["pbrMetallicRoughness"]["roughnessFactor"] == 0.5
    for name in ("textures", "samplers", "images"):
        assert written[name][: len(given[name])] == given[name], name
    assert written["nodes"] == given["nodes"] and written["scenes"] == given["scenes"]
    assert written["asset"]["generator"] == f"Blender I/O v4.2.0; {GENERATOR}"

    # Through extrutool again: its own entry is replaced, not repeated.
    again = tmp_path / "again.glb"
    assert main(["unwrap", str(out), "-o", str(again)]) == 0
    assert _glb_json(again)["asset"]["generator"] == f"Blender I/O v4.2.0; {GENERATOR}"
    assert _glb_json(again)["materials"] == written["materials"]


@pytest.mark.parametrize(
    ("given", "expected"),
    [
        ({"version": "2.0"}, GENERATOR),
        ({"version": "2.0", "generator": "pygltflib@v1.16.5"}, f"pygltflib@v1.16.5; {GENERATOR}"),
        ({"version": "2.0", "generator": "Tool A; extrutool 0.0.1"}, f"Tool A; {GENERATOR}"),
    ],
)
def test_the_generator_of_inputs_with_and_without_one(tmp_path, map_file, given, expected):
    source = _textured_asset(tmp_path / "in.glb")
    document = _glb_json(source)
    document["asset"] = given
    blob = pygltflib.GLTF2().load(str(source)).binary_blob()
    _write_glb(source, document, blob)
    out = tmp_path / "out.glb"
    assert main(["unwrap", str(source), "-o", str(out)]) == 0
    assert _glb_json(out)["asset"]["generator"] == expected


def test_assets_made_in_memory_name_extrutool_alone(tmp_path):
    extrutool.save_asset(
        extrutool.apply(builtin.quad(), extrutool.bake(builtin.shape_sheet_image(32)), depth=0.05), tmp_path / "q.glb"
    )
    assert _glb_json(tmp_path / "q.glb")["asset"]["generator"] == GENERATOR
