"""Texture formats beyond glTF's core PNG and JPEG (issue 18): WebP (``EXT_texture_webp``, what
``gltf-transform webp`` writes, marked required) is decoded by the preview; KTX2
(``KHR_texture_basisu``) is carried through ``apply`` and ``unwrap`` untouched, and the preview
refuses an asset that requires it with advice instead of a bare extension name."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import extrutool
from extrutool.core.errors import InputError
from tests import procedural
from tests.conftest import deliberately_invalid
from tests.glb import image_bytes, read_glb, with_appended_image, write_glb

SIZE = (64, 64)


def _with_texture_image(path: Path, out: Path, data: bytes, mime: str, extension: str) -> Path:
    """``path`` with texture 0's image moved to a new image of ``data`` named by ``extension``
    (the extension required, and no core source: as gltf-transform writes it)."""
    gltf, blob = read_glb(path)
    view, blob = with_appended_image(gltf, blob, data)
    gltf["images"].append({"bufferView": view, "mimeType": mime})
    texture = gltf["textures"][0]
    del texture["source"]
    texture["extensions"] = {extension: {"source": len(gltf["images"]) - 1}}
    for key in ("extensionsUsed", "extensionsRequired"):
        gltf[key] = [*gltf.get(key, []), extension]
    return write_glb(out, gltf, blob)


def _textured_asset(tmp_path: Path) -> Path:
    """The rich asset with a 16x16 texture of distinct colours (the red 4x4 one would hide a
    decoder that reads the wrong texels)."""
    gltf, blob = read_glb(procedural.rich_asset(tmp_path / "rich.glb"))
    rng = np.random.default_rng(18)
    pixels = np.concatenate([rng.integers(0, 256, (16, 16, 3)), np.full((16, 16, 1), 255)], axis=2).astype(np.uint8)
    png = io.BytesIO()
    Image.fromarray(pixels).save(png, format="PNG")
    gltf["images"][0]["bufferView"], blob = with_appended_image(gltf, blob, png.getvalue())
    return write_glb(tmp_path / "textured.glb", gltf, blob)


def _image_bytes(path: Path, image: int) -> bytes:
    return image_bytes(*read_glb(path), image)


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
    gltf, _ = read_glb(out)
    assert "KHR_texture_basisu" in gltf["extensionsRequired"]
    carried = gltf["textures"][0]["extensions"]["KHR_texture_basisu"]["source"]
    assert _image_bytes(out, carried) == ktx2
