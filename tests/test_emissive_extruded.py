"""An extruded material keeps every texture of its own: ``apply`` adds fallback textures (a shape
mask, a normal map) that the preview leaves out, and leaving them out must not take the
material's other slots with them. A slot that has no fallback (metallic-roughness, occlusion,
emissive) holding an unnamed texture, as most assets' textures are (Khronos' DamagedHelmet
among them), once counted as a fallback, so the preview drew emissiveFactor unscaled: white.

Ground truth: the numpy BRDF of tests/brdf_reference.py for the plain quad, compared with the
extruded asset's preview on its top faces (hit depth 0: the polygon itself, shaded as it was).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera
from extrutool.core.errors import ExtrutoolWarning
from extrutool.gltf.fallback import is_fallback_texture
from extrutool.gltf.scene import load_scene

from .brdf_reference import (
    Agreement,
    Material,
    PbrScene,
    ReferenceImage,
    Texture,
    TextureSlot,
    agreement,
    render_reference,
)
from .pbr_assets import normal_texture, quad, random_texture, write_scene

SIZE = (128, 128)
CAMERA = Camera(eye=(0.45, 0.35, 2.8), target=(0.0, 0.0, 0.0))
LIGHT = (-0.4, 0.6, 0.7)
DEPTH = 0.05
#: In 8-bit levels over the top faces (test_brdf's); measured: MAE 0.12, max 1, plain and extruded.
MEAN_LEVELS = 0.5
MAX_LEVELS = 3.0
MIN_COMPARED = 2500
SLOTS = ("base_color", "metallic_roughness", "normal", "occlusion", "emissive")


def _all_slots_material() -> Material:
    """Five different random textures, unnamed as pbr_assets writes them, and an emissive factor
    below saturation: any slot dropped, or read from another slot's texture unit, changes the
    tops by far more than the tolerance (checked below against the reference itself)."""
    metallic_roughness = random_texture(22).pixels.copy()
    metallic_roughness[..., 1] = 64 + (metallic_roughness[..., 1].astype(np.int64) * 191) // 255  # no mirror texels
    return Material(
        base_color=(0.9, 0.85, 0.8, 1.0),
        metallic=0.7,
        roughness=0.9,
        emissive=(0.45, 0.35, 0.3),
        occlusion_strength=0.8,
        normal_scale=0.8,
        base_color_texture=TextureSlot(random_texture(11)),
        metallic_roughness_texture=TextureSlot(Texture(metallic_roughness)),
        normal_texture=TextureSlot(normal_texture(33)),
        occlusion_texture=TextureSlot(random_texture(44)),
        emissive_texture=TextureSlot(random_texture(55)),
    )


def _scene() -> PbrScene:
    return PbrScene((quad(_all_slots_material(), u_axis=(1.5, 0.0, -0.25), up_axis=(0.0, 1.5, 0.2), tangents=True),))


def _disk_map(size: int = 64) -> extrutool.ExtrusionMap:
    y, x = np.mgrid[0:size, 0:size] + 0.5
    return extrutool.bake(np.hypot(x - size / 2, y - size / 2) < 0.3 * size)


def _extruded(tmp_path: Path) -> tuple[Path, Path]:
    plain = write_scene(_scene(), tmp_path / "plain.glb")
    extruded = tmp_path / "extruded.glb"
    # The material has a base colour and a normal map of its own: apply says so, and adds no fallbacks.
    with pytest.warns(ExtrutoolWarning, match="keeps its"):
        asset = extrutool.apply(plain, _disk_map(), depth=DEPTH)
    extrutool.save_asset(asset, extruded)
    return plain, extruded


def _tops_agreement(image: np.ndarray, hit_depth: np.ndarray, reference: ReferenceImage) -> Agreement:
    """The agreement over the top faces only: walls and the floor are not the plain surface."""
    tops = (image[..., 3] > 0) & (hit_depth == 0.0)
    return agreement(image, replace(reference, excluded=reference.excluded | ~tops))


def test_no_slot_without_a_fallback_takes_an_unnamed_texture_for_one():
    """The legacy rule knows fallbacks by name in the two slots apply fills; an unnamed texture
    without extras is no fallback in any slot."""
    for slot in SLOTS:
        assert not is_fallback_texture(slot, None, {}), slot
        assert not is_fallback_texture(slot, None, None), slot
    assert is_fallback_texture("base_color", "shape mask", {})
    assert is_fallback_texture("normal", "shape normals", {})
    assert not is_fallback_texture("emissive", "shape mask", {})


def test_apply_keeps_every_slot_of_a_material_with_unnamed_textures(tmp_path):
    """Read back, the extruded material has the very slots (texture, UV set) the plain one has."""
    plain, extruded = _extruded(tmp_path)
    before = load_scene(plain).primitives[0].material.textures()
    after = load_scene(extruded).primitives[0].material.textures()
    assert sorted(before) == sorted(SLOTS)
    assert {slot: ref.tex_coord for slot, ref in after.items()} == {slot: ref.tex_coord for slot, ref in before.items()}


def test_a_wrong_reference_misses_the_tolerance_on_the_tops():
    """The comparison below can fail: each slot left out of the reference (as a dropped slot, or
    one read from a unit holding a flat texture, would draw it), and the emissive texture read
    from the base colour's texture, move the tops' pixels beyond it."""
    scene = _scene()
    reference = render_reference(scene, CAMERA, (LIGHT,), SIZE)
    hit_depth = np.zeros(SIZE[::-1])  # the plain quad: all of it is "top"
    material = scene.primitives[0].material
    wrong = {f"no {slot}": {f"{slot}_texture": None} for slot in SLOTS}
    wrong["emissive from base colour"] = {"emissive_texture": material.base_color_texture}
    for name, change in wrong.items():
        image = render_reference(
            scene, CAMERA, (LIGHT,), SIZE, material_override=lambda m, change=change: replace(m, **change)
        ).image
        result = _tops_agreement(image, hit_depth, reference)
        assert result.compared_pixels >= MIN_COMPARED
        assert not result.within(MEAN_LEVELS, MAX_LEVELS), (name, result.describe())


@pytest.mark.parametrize("extrude", [False, True], ids=["plain", "extruded"])
def test_the_tops_of_an_extruded_five_texture_material_shade_as_the_reference(gl, tmp_path, extrude):
    """Plain and extruded, the quad's pixels at its own level (all of the plain one, the tops of
    the extruded one) are the numpy BRDF's, emission included: every slot read, each from its
    own texture."""
    plain, extruded = _extruded(tmp_path)
    stats = extrutool.preview_stats(extruded if extrude else plain, size=SIZE, camera=CAMERA, light=[LIGHT])
    reference = render_reference(_scene(), CAMERA, (LIGHT,), SIZE)
    result = _tops_agreement(stats.image, stats.hit_depth, reference)
    assert result.compared_pixels >= MIN_COMPARED, result.describe()
    assert result.within(MEAN_LEVELS, MAX_LEVELS), result.describe()
    if extrude:
        # The extrusion is there: the disk alone drawn (no floor), its walls seen below its tops.
        drawn = stats.image[..., 3] > 0
        assert drawn.sum() < 0.5 * reference.covered.sum()
        assert (stats.hit_depth[drawn] > 0.0).sum() > 20
