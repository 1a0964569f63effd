"""Texture formats beyond glTF's core PNG and JPEG (issue 18): WebP (``EXT_texture_webp``, what
``gltf-transform webp`` writes, marked required) is decoded by the preview; KTX2
(``KHR_texture_basisu``) is carried through ``apply`` and ``unwrap`` untouched, and the preview
refuses an asset that requires it with advice instead of a bare extension name."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from PIL import Image

import extrutool
from extrutool.core.errors import InputError
from tests import procedural
from tests.conftest import deliberately_invalid

SIZE = (64, 64)


def _json_and_blob(path: Path) -> tuple[dict, bytes]:
    gltf = pygltflib.GLTF2().load(str(path))
    return json.loads(gltf.to_json()), gltf.binary_blob()


def _with_texture_image(path: Path, out: Path, data: bytes, mime: str, extension: str) -> Path:
    """``path`` with texture 0's image moved to a new image of ``data`` named by ``extension``
    (the extension required, and no core source: as gltf-transform writes it)."""
    gltf, blob = _json_and_blob(path)
    padded = blob + b"\0" * (-len(blob) % 4)
    gltf["bufferViews"].append({"buffer": 0, "byteOffset": len(padded), "byteLength": len(data)})
    gltf["images"].append({"bufferView": len(gltf["bufferViews"]) - 1, "mimeType": mime})
    texture = gltf["textures"][0]
    del texture["source"]
    texture["extensions"] = {extension: {"source": len(gltf["images"]) - 1}}
    for key in ("extensionsUsed", "extensionsRequired"):
        gltf[key] = [*gltf.get(key, []), extension]
    blob = padded + data + b"\0" * (-len(data) % 4)
    gltf["buffers"][0]["byteLength"] = len(blob)
    written = pygltflib.GLTF2.from_json(json.dumps(gltf))
    written.set_binary_blob(blob)
    written.save_binary(str(out))
    return out


def _textured_asset(tmp_path: Path) -> Path:
    """The rich asset with a 16x16 texture of distinct colours (the red 4x4 one would hide a
    decoder that reads the wrong texels)."""
    path = procedural.rich_asset(tmp_path / "rich.glb")
    gltf, blob = _json_and_blob(path)
    rng = np.random.default_rng(18)
    pixels = np.concatenate([rng.integers(0, 256, (16, 16, 3)), np.full((16, 16, 1), 255)], axis=2).astype(np.uint8)
    png = io.BytesIO()
    Image.fromarray(pixels).save(png, format="PNG")
    view = gltf["bufferViews"][gltf["images"][0]["bufferView"]]
    padded = blob + b"\0" * (-len(blob) % 4)
    view.update(byteOffset=len(padded), byteLength=len(png.getvalue()))
    blob = padded + png.getvalue() + b"\0" * (-len(png.getvalue()) % 4)
    gltf["buffers"][0]["byteLength"] = len(blob)
    written = pygltflib.GLTF2.from_json(json.dumps(gltf))
    written.set_binary_blob(blob)
    out = tmp_path / "textured.glb"
    written.save_binary(str(out))
    return out


def _image_bytes(path: Path, image: int) -> bytes:
    gltf, blob = _json_and_blob(path)
    view = gltf["bufferViews"][gltf["images"][image]["bufferView"]]
    return blob[view.get("byteOffset", 0) : view.get("byteOffset", 0) + view["byteLength"]]


def test_a_webp_texture_previews_as_its_png(tmp_path):
    source = _textured_asset(tmp_path)
    with Image.open(io.BytesIO(_image_bytes(source, 0))) as png:
        webp = io.BytesIO()
        png.save(webp, format="WEBP", lossless=True)
    converted = _with_texture_image(source, tmp_path / "webp.glb", webp.getvalue(), "image/webp", "EXT_texture_webp")
    expected = extrutool.preview(source, size=SIZE)
    rendered = extrutool.preview(converted, size=SIZE)
    assert (expected[..., 3] > 0).sum() > 300
    np.testing.assert_array_equal(rendered, expected)
    assert extrutool.validate(converted).schema_problem is None


def test_ktx2_is_carried_by_apply_and_refused_with_advice_by_the_preview(tmp_path):
    source = _textured_asset(tmp_path)
    # A KTX2 file's identifier and enough bytes to stand for one: apply never decodes it.
    ktx2 = b"\xabKTX 20\xbb\r\n\x1a\n" + bytes(range(256)) * 4
    compressed = deliberately_invalid(
        _with_texture_image(source, tmp_path / "ktx2.glb", ktx2, "image/ktx2", "KHR_texture_basisu")
    )
    with pytest.raises(InputError, match=r"KHR_texture_basisu \(extrutool decodes PNG, JPEG and WebP images, not KTX2"):
        extrutool.preview(compressed, size=SIZE)
    report = extrutool.validate(compressed)
    assert "preview refuses it (apply and unwrap carry its images through)" in report.schema_problem
    emap = extrutool.bake(np.pad(np.ones((12, 12), bool), 10), max_distance=6)
    asset = extrutool.apply(compressed, emap, depth=0.05, materials=["panel"])
    # The Khronos validator (2.0.0-dev.3.10) does not know KTX2: it warns on any basisu image.
    out = deliberately_invalid(extrutool.save_asset(asset, tmp_path / "applied.glb"))
    gltf, _ = _json_and_blob(out)
    assert "KHR_texture_basisu" in gltf["extensionsRequired"]
    carried = gltf["textures"][0]["extensions"]["KHR_texture_basisu"]["source"]
    assert _image_bytes(out, carried) == ktx2
