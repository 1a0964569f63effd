"""The map link's identity (issue 18): every extrutool material's ``extrusionMap`` and
``chartMap`` carry a digest of the map's texels, so a tool that renumbers or drops the textures
(any tool that does not know extrutool's extras) cannot make a reader march the wrong image.

The renumbering here is done by hand, as such a tool does it: the texture list reordered and
every core texture reference remapped, the extras left as they were. The real gltf-transform
CLI's commands are tests/test_gltf_transform.py's.
"""

from __future__ import annotations

import hashlib
import io
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import extrutool
from extrutool.commands.main import main
from extrutool.core.errors import InputError
from extrutool.gltf.extras import EXTRAS_KEY
from extrutool.gltf.identity import MapLinkWarning
from extrutool.gltf.reader import GltfReader
from extrutool.gltf.scene import load_scene
from tests import procedural
from tests.conftest import deliberately_invalid
from tests.glb import image_bytes, read_glb, with_appended_image, write_glb

SIZE = (72, 72)


def _mask() -> np.ndarray:
    mask = np.zeros((40, 56), bool)
    mask[8:30, 10:24] = True
    mask[14:34, 32:48] = True
    return mask


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> dict[str, Path]:
    """An unwrapped box (extrusion map and chart map, tiled fallback) and a two-material asset
    with one material extruded."""
    folder = tmp_path_factory.mktemp("identity")
    emap = extrutool.bake(_mask(), max_distance=8)
    box = procedural.split_box(folder / "box-input.glb")
    unwrapped = folder / "box.glb"
    extrutool.save_asset(extrutool.apply(box, emap, depth=0.08, unwrap=True), unwrapped)
    rich = procedural.rich_asset(folder / "rich-input.glb")
    panels = folder / "panels.glb"
    extrutool.save_asset(extrutool.apply(rich, emap, depth=0.05, materials=["panel"], tiles=(2, 2)), panels)
    return {"box": unwrapped, "panels": panels}


def _links(data: dict) -> list[tuple[str, dict]]:
    found = []
    for material in data["materials"]:
        ours = (material.get("extras") or {}).get(EXTRAS_KEY)
        if ours:
            found += [(field, ours[field]) for field in ("extrusionMap", "chartMap") if field in ours]
    return found


def _renumbered(path: Path, out: Path) -> Path:
    """The asset as a renumbering tool writes it: textures in reverse order, every core texture
    reference remapped, extras untouched."""
    data, blob = read_glb(path)
    count = len(data["textures"])
    data["textures"] = data["textures"][::-1]

    def remap(value: object, in_extras: bool = False) -> None:
        if isinstance(value, dict):
            if not in_extras and "index" in value and isinstance(value["index"], int):
                value["index"] = count - 1 - value["index"]
            for key, child in value.items():
                remap(child, in_extras or key == "extras")
        elif isinstance(value, list):
            for child in value:
                remap(child, in_extras)

    remap(data["materials"])
    return write_glb(out, data, blob)


def _with_image(path: Path, out: Path, image: int, new_bytes: bytes) -> Path:
    """The asset with image ``image``'s bytes replaced (appended at the blob's end)."""
    data, blob = read_glb(path)
    data["images"][image]["bufferView"], blob = with_appended_image(data, blob, new_bytes)
    return write_glb(out, data, blob)


def _preview(path: Path) -> np.ndarray:
    return extrutool.preview(path, size=SIZE, eye=(1.4, 1.1, 1.8))


def _texels_digest(png: bytes) -> str:
    """The digest as docs/format.md defines it, computed from the PNG with Pillow."""
    with Image.open(io.BytesIO(png)) as image:
        rgba = np.asarray(image.convert("RGBA"))
    height, width = rgba.shape[:2]
    header = f"extrutool texels {width}x{height} rgba8\n".encode()
    return "sha256:" + hashlib.sha256(header + rgba.tobytes()).hexdigest()


def test_links_carry_the_digest_of_their_maps_texels(assets):
    for name in ("box", "panels"):
        data, blob = read_glb(assets[name])
        links = _links(data)
        assert {field for field, _ in links} == ({"extrusionMap", "chartMap"} if name == "box" else {"extrusionMap"})
        for _, link in links:
            png = image_bytes(data, blob, data["textures"][link["index"]]["source"])
            assert link["digest"] == _texels_digest(png)


def test_renumbered_textures_are_found_again_by_their_digest(assets, tmp_path):
    for name, path in assets.items():
        stale = _renumbered(path, tmp_path / f"{name}-renumbered.glb")
        data, _ = read_glb(stale)
        assert any(
            data["textures"][link["index"]] != read_glb(path)[0]["textures"][link["index"]] for _, link in _links(data)
        )
        with pytest.warns(MapLinkWarning, match="has the map's digest and is used instead"):
            moved = _preview(stale)
        expected = _preview(path)
        assert (moved[..., 3] > 0).sum() > 500
        np.testing.assert_array_equal(moved, expected)
        report = extrutool.validate(stale)
        assert not report.ok and "has the map's digest" in report.schema_problem
        assert report.errors == 0  # the Khronos half has nothing against a renumbering


def test_a_stale_link_without_its_digest_renders_the_wrong_image(assets, tmp_path):
    """The control: the same renumbering with the digests removed is not caught, so the digest
    is what catches it above."""
    data, blob = read_glb(_renumbered(assets["panels"], tmp_path / "renumbered.glb"))
    for _, link in _links(data):
        del link["digest"]
    blind = write_glb(tmp_path / "blind.glb", data, blob)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MapLinkWarning)
        wrong = _preview(blind)  # the texture it names now is RGBA and of the map's size
    assert not np.array_equal(wrong, _preview(assets["panels"]))


def test_a_map_that_is_gone_is_refused_in_one_line(assets, tmp_path, capfd):
    data, blob = read_glb(assets["panels"])
    (_, link), *_ = _links(data)
    image = data["textures"][link["index"]]["source"]
    with Image.open(io.BytesIO(image_bytes(data, blob, image))) as decoded:
        pixels = np.asarray(decoded).copy()
    pixels[0, 0, 2] ^= 1  # one texel's distance off by one level: the map is no longer the map
    changed = io.BytesIO()
    Image.fromarray(pixels).save(changed, format="PNG")
    broken = deliberately_invalid(_with_image(assets["panels"], tmp_path / "gone.glb", image, changed.getvalue()))
    out = tmp_path / "gone.png"
    status = main(["preview", str(broken), "-o", str(out), "--size", "32x32"])
    captured = capfd.readouterr()
    assert status == 1 and not out.exists()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert "the map is gone" in lines[0] and "extrutool gltf-transform" in lines[0] and "gone.glb" in lines[0]
    report = extrutool.validate(broken)
    assert not report.ok and "the map is gone" in report.schema_problem


def test_an_index_past_the_textures_is_found_again(assets, tmp_path):
    data, blob = read_glb(assets["panels"])
    for _, link in _links(data):
        link["index"] = len(data["textures"]) + 3
    stale = write_glb(tmp_path / "past.glb", data, blob)
    with pytest.warns(MapLinkWarning, match="names no texture"):
        np.testing.assert_array_equal(_preview(stale), _preview(assets["panels"]))


def test_a_lossless_reencoding_keeps_the_identity(assets, tmp_path):
    """Another PNG encoder (Pillow, maximum compression) gives other bytes but the same texels."""
    data, blob = read_glb(assets["panels"])
    (_, link), *_ = _links(data)
    image = data["textures"][link["index"]]["source"]
    original = image_bytes(data, blob, image)
    with Image.open(io.BytesIO(original)) as decoded:
        again = io.BytesIO()
        decoded.save(again, format="PNG", optimize=True, compress_level=9)
    assert again.getvalue() != original
    reencoded = _with_image(assets["panels"], tmp_path / "reencoded.glb", image, again.getvalue())
    with warnings.catch_warnings():
        warnings.simplefilter("error", MapLinkWarning)
        np.testing.assert_array_equal(_preview(reencoded), _preview(assets["panels"]))


def test_links_written_before_digests_still_read(assets, tmp_path):
    data, blob = read_glb(assets["box"])
    for _, link in _links(data):
        del link["digest"]
    legacy = write_glb(tmp_path / "legacy.glb", data, blob)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MapLinkWarning)
        np.testing.assert_array_equal(_preview(legacy), _preview(assets["box"]))
    assert extrutool.validate(legacy).ok


def test_a_stale_link_to_an_image_over_the_limits_is_still_searched(assets, tmp_path):
    """A link whose image's header claims more pixels than the limits allow is stale like any
    other: the map is found again by its digest, not the asset refused."""
    data, blob = read_glb(assets["box"])
    header = struct.pack(">IIBBBBB", 20000, 20000, 8, 6, 0, 0, 0)
    ihdr = struct.pack(">I", len(header)) + b"IHDR" + header + struct.pack(">I", zlib.crc32(b"IHDR" + header))
    huge = b"\x89PNG\r\n\x1a\n" + ihdr  # a header alone: nothing is decoded
    view, blob = with_appended_image(data, blob, huge)
    data["images"].append({"bufferView": view, "mimeType": "image/png"})
    data["textures"].append({"source": len(data["images"]) - 1})
    dict(_links(data))["extrusionMap"]["index"] = len(data["textures"]) - 1
    stale = deliberately_invalid(write_glb(tmp_path / "stale-huge.glb", data, blob))  # the header alone
    with pytest.warns(MapLinkWarning, match=r"names an image extrutool will not decode \(.*20000x20000"):
        np.testing.assert_array_equal(_preview(stale), _preview(assets["box"]))


def test_a_link_without_a_digest_is_refused_from_its_images_header(assets, tmp_path, monkeypatch):
    """A legacy link (no digest) whose image's header gives another size than mapSize is refused
    before the image is decoded: its header is all it takes, however large the image claims to be."""
    data, blob = read_glb(assets["box"])
    for _, link in _links(data):
        del link["digest"]
    link = dict(_links(data))["extrusionMap"]
    image = data["textures"][link["index"]]["source"]
    small = io.BytesIO()
    Image.new("RGBA", (16, 16), (255, 128, 128, 255)).save(small, format="PNG")
    data["images"][image]["bufferView"], blob = with_appended_image(data, blob, small.getvalue())
    legacy = write_glb(tmp_path / "legacy-small.glb", data, blob)
    decoded: list[int] = []
    image_pixels = GltfReader.image_pixels

    def counting(self, index, **kwargs):
        decoded.append(index)
        return image_pixels(self, index, **kwargs)

    monkeypatch.setattr(GltfReader, "image_pixels", counting)
    with pytest.raises(
        InputError, match=r"extrusionMap\.index \d+ names a 16x16 image, which cannot hold the \d+x\d+ map"
    ):
        load_scene(legacy)
    assert image not in decoded


@pytest.mark.parametrize("digest", ["md5:0123", "sha256:" + "A" * 64, "sha256:" + "0" * 63, 7])
def test_a_malformed_digest_is_a_schema_error(assets, tmp_path, digest):
    data, blob = read_glb(assets["panels"])
    (_, link), *_ = _links(data)
    link["digest"] = digest
    bad = write_glb(tmp_path / "bad-digest.glb", data, blob)
    with pytest.raises(InputError, match=r"extrusionMap\.digest must be 'sha256:' and 64 lowercase hex digits"):
        _preview(bad)


def test_apply_repairs_a_stale_link_on_the_materials_it_keeps(assets, tmp_path):
    """apply on an asset another tool renumbered: the material it does not target keeps its
    extrusion, with its link pointing at its map again."""
    stale = _renumbered(assets["panels"], tmp_path / "renumbered.glb")
    emap = extrutool.bake(_mask()[::-1], max_distance=8)
    with pytest.warns(MapLinkWarning, match="the output links it again"):
        asset = extrutool.apply(stale, emap, depth=0.03, materials=["painted"])
    repaired = extrutool.save_asset(asset, tmp_path / "repaired.glb")
    data, blob = read_glb(repaired)
    panel = next(m for m in data["materials"] if m["name"] == "panel")
    link = panel["extras"][EXTRAS_KEY]["extrusionMap"]
    assert link["digest"] == _texels_digest(image_bytes(data, blob, data["textures"][link["index"]]["source"]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", MapLinkWarning)
        assert extrutool.validate(repaired).ok


def _without_texture_marks(path: Path, out: Path, drop_digests: bool = False) -> Path:
    """The asset as gltf-transform writes it without extrutool's extension: texture definitions
    lose their names and extras (the fallbacks' marks); optionally the extras' fallback digests
    go too (the control)."""
    data, blob = read_glb(path)
    for texture in data["textures"]:
        texture.pop("name", None)
        texture.pop("extras", None)
    for image in data["images"]:
        image.pop("name", None)
    if drop_digests:
        for material in data["materials"]:
            (material.get("extras") or {}).get(EXTRAS_KEY, {}).pop("fallbacks", None)
    return write_glb(out, data, blob)


def test_fallbacks_are_known_by_their_digest_where_their_marks_are_lost(assets, tmp_path):
    data, _ = read_glb(assets["panels"])
    panel = next(m for m in data["materials"] if m["name"] == "panel")
    assert set(panel["extras"][EXTRAS_KEY]["fallbacks"]) == {"baseColorTexture", "normalTexture"}
    unmarked = _without_texture_marks(assets["panels"], tmp_path / "unmarked.glb")
    np.testing.assert_array_equal(_preview(unmarked), _preview(assets["panels"]))
    # The control: without the digests the fallbacks are drawn as the material's own textures.
    blind = _without_texture_marks(assets["panels"], tmp_path / "blind.glb", drop_digests=True)
    assert not np.array_equal(_preview(blind), _preview(assets["panels"]))


def test_applying_again_replaces_the_previous_maps_fallbacks(assets, tmp_path):
    """A second apply on an extruded material gives plain viewers the new map's shapes, not the
    first map's, whether or not the fallbacks kept their marks."""
    other = np.zeros((40, 56), bool)
    other[4:36, 20:36] = True
    emap = extrutool.bake(other, max_distance=8)
    for name, source in (
        ("marked", assets["panels"]),
        ("unmarked", _without_texture_marks(assets["panels"], tmp_path / "u.glb")),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("error", extrutool.ExtrutoolWarning)
            asset = extrutool.apply(source, emap, depth=0.05, materials=["panel"], tiles=(2, 2))
        again = extrutool.save_asset(asset, tmp_path / f"again-{name}.glb")
        data, blob = read_glb(again)
        panel = next(m for m in data["materials"] if m["name"] == "panel")
        mask_png = image_bytes(
            data, blob, data["textures"][panel["pbrMetallicRoughness"]["baseColorTexture"]["index"]]["source"]
        )
        with Image.open(io.BytesIO(mask_png)) as mask:
            alpha = np.asarray(mask.convert("RGBA"))[..., 3]
        np.testing.assert_array_equal(alpha > 127, other)
        assert panel["alphaMode"] == "MASK"
        assert extrutool.validate(again).ok


def test_applying_the_map_again_mends_an_asset_whose_map_is_gone(assets, tmp_path):
    """The refusal's advice works: apply on the material whose map is gone gives it the map
    again; on another material the lost map's material is refused as it would be rendered."""
    data, blob = read_glb(assets["panels"])
    (_, link), *_ = _links(data)
    image = data["textures"][link["index"]]["source"]
    with Image.open(io.BytesIO(image_bytes(data, blob, image))) as decoded:
        pixels = np.asarray(decoded).copy()
    pixels[0, 0, 2] ^= 1
    changed = io.BytesIO()
    Image.fromarray(pixels).save(changed, format="PNG")
    gone = deliberately_invalid(_with_image(assets["panels"], tmp_path / "gone.glb", image, changed.getvalue()))
    emap = extrutool.bake(_mask(), max_distance=8)
    with pytest.raises(InputError, match="the map is gone"):
        extrutool.apply(gone, emap, depth=0.05, materials=["painted"])
    mended = extrutool.save_asset(
        extrutool.apply(gone, emap, depth=0.05, materials=["panel"], tiles=(2, 2)), tmp_path / "mended.glb"
    )
    assert extrutool.validate(mended).ok
    np.testing.assert_array_equal(_preview(mended), _preview(assets["panels"]))
