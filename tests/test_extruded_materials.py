"""Extrusions keep the targeted material: tops, walls and the floor read the material's textures
at the point the march meets (as parallax occlusion mapping offsets its reads), and ``apply
--floor`` keeps a textured asset's coverage and colours.

Ground truth: the textures' own texels, looked up in numpy at the UV the march reports (the
``uv`` debug view), and the plain asset's own preview where the extrusion shows the surface.
"""

from __future__ import annotations

import numpy as np

import extrutool
from extrutool.core.camera import Camera

from . import real_assets

SIZE = (240, 240)
DEPTH = 0.06


def _ring_map(size: int = 128) -> extrutool.ExtrusionMap:
    y, x = np.mgrid[0:size, 0:size] + 0.5
    radius = np.hypot(x - size / 2, y - size / 2) / size
    return extrutool.bake((radius > 0.18) & (radius < 0.3))


def _camera(eye: tuple[float, float, float] = (1.3, 1.1, 1.7)) -> Camera:
    """A close three-quarter view of the unit box: three faces, the front one at 40 degrees or so."""
    return Camera(eye, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), fov_deg=45.0)


def test_floor_keeps_the_assets_coverage_and_colours(gl, tmp_path):
    """A textured box with an embossed ring on every face: the same pixels drawn as the plain
    box, and where the extrusion shows the surface itself (top faces, hit depth 0) the same
    colours, its own five textures included."""
    box = real_assets.textured_box(tmp_path / "box.glb")
    embossed = tmp_path / "embossed.glb"
    extrutool.save_asset(extrutool.apply(box, _ring_map(), depth=DEPTH, floor=True), embossed)
    camera = _camera()
    plain = extrutool.preview(box, size=SIZE, camera=camera).astype(int)
    stats = extrutool.preview_stats(embossed, size=SIZE, camera=camera)
    shown = stats.image.astype(int)
    assert np.array_equal(shown[..., 3] > 0, plain[..., 3] > 0), "the floor must keep the box's coverage"
    tops = (shown[..., 3] > 0) & (stats.hit_depth == 0.0)
    floor = (shown[..., 3] > 0) & (stats.hit_depth > 0.999)
    assert tops.sum() > 3000 and floor.sum() > 1000
    difference = np.abs(shown[..., :3] - plain[..., :3]).max(axis=-1)
    assert np.mean(difference[tops] <= 1) >= 0.995, "the surface at its own level must look as it did"
    # The floor is the same material, deeper: its colours are the box's, not a flat grey.
    floor_colors = shown[..., :3][floor]
    assert floor_colors.std(axis=0).max() > 20, "the floor must carry the box's texture"


def test_walls_and_floor_read_the_base_colour_at_the_hit(gl, tmp_path):
    """On a checkered box with cut-out rings (no floor) and with a floor: every pixel's colour
    comes from the checker cell under the point the march met (its UV from the debug view), not
    the cell under the fragment: red cells give red pixels, green cells green ones."""
    box = real_assets.textured_box(tmp_path / "box.glb")
    checker = real_assets.box_textures()["base_color"][..., :3].astype(float)
    for floor in (False, True):
        path = tmp_path / f"rings-{floor}.glb"
        extrutool.save_asset(extrutool.apply(box, _ring_map(), depth=DEPTH, floor=floor), path)
        camera = _camera((-1.5, 1.2, 1.4))
        shown = extrutool.preview(path, size=SIZE, camera=camera).astype(float)
        uv_view = extrutool.preview(path, size=SIZE, camera=camera, debug="uv").astype(float)
        stats = extrutool.preview_stats(path, size=SIZE, camera=camera)
        below = (shown[..., 3] > 0) & (stats.hit_depth > 0.05)  # walls and floor: off the fragment's UV
        assert below.sum() > 800
        uv = uv_view[..., :2][below] / 255.0
        size = checker.shape[0]
        texel = np.clip((uv * size).astype(int), 0, size - 1)
        expected = checker[texel[:, 1], texel[:, 0]]
        # Compare the hue only (lighting scales colours): red cells have R > G, green ones G > R,
        # away from the cells' grooves and logo, where the checker is neither.
        pure = np.abs(expected[:, 0] - expected[:, 1]) > 100
        got = shown[..., :3][below][pure]
        agree = (got[:, 0] > got[:, 1]) == (expected[pure][:, 0] > expected[pure][:, 1])
        assert pure.sum() > 300
        assert agree.mean() >= 0.97, (floor, agree.mean())
        # The same pixels read at the fragment's own UV would disagree far more often.
        plain_uv = extrutool.preview(box, size=SIZE, camera=camera, debug="uv").astype(float)[..., :2][below] / 255.0
        own_texel = np.clip((plain_uv * size).astype(int), 0, size - 1)
        own = checker[own_texel[:, 1], own_texel[:, 0]]
        own_agree = (got[:, 0] > got[:, 1]) == (own[pure][:, 0] > own[pure][:, 1])
        assert own_agree.mean() < agree.mean() - 0.05, (floor, own_agree.mean(), agree.mean())


def test_top_faces_take_the_materials_normal_map_and_walls_the_extrusions(gl, tmp_path):
    """The normals view: tops carry the box's bevelled normal map (not flat), walls the
    extrusion's wall normal (perpendicular to the face)."""
    box = real_assets.textured_box(tmp_path / "box.glb")
    path = tmp_path / "rings.glb"
    extrutool.save_asset(extrutool.apply(box, _ring_map(), depth=DEPTH, floor=True), path)
    camera = _camera()
    normals = extrutool.preview(path, size=SIZE, camera=camera, debug="normals").astype(float)[..., :3] / 127.5 - 1.0
    plain = extrutool.preview(box, size=SIZE, camera=camera, debug="normals").astype(float)[..., :3] / 127.5 - 1.0
    stats = extrutool.preview_stats(path, size=SIZE, camera=camera)
    drawn = stats.image[..., 3] > 0
    tops = drawn & (stats.hit_depth == 0.0)
    angle = np.degrees(np.arccos(np.clip(np.sum(normals * plain, axis=-1), -1.0, 1.0)))
    assert np.median(angle[tops]) < 3.0, "tops must carry the material's own normals"
    walls = drawn & (stats.hit_depth > 0.05) & (stats.hit_depth < 0.95)
    assert walls.sum() > 300
    # A wall's normal lies in the face's plane: perpendicular to the plain surface's mean normal
    # there (the box's normal map leans by less than 30 degrees).
    lean = np.degrees(np.arcsin(np.clip(np.abs(np.sum(normals * plain, axis=-1)), 0.0, 1.0)))
    assert np.median(lean[walls]) < 30.0


def test_the_preview_leaves_out_the_fallback_textures_apply_added(tmp_path):
    """``apply`` gives plain viewers the shape as an alpha mask and a baked normal map; extrutool's
    own preview draws the real extrusion instead, so it reads the material without them (marked
    in the textures' extras, or, in assets from before the mark, known by name) and keeps a
    texture of the user's own that happens to share a name."""
    import pygltflib

    from extrutool.demo import builtin
    from extrutool.gltf.scene import load_scene

    path = tmp_path / "quad.glb"
    extrutool.save_asset(extrutool.apply(builtin.quad(), _ring_map(), depth=DEPTH), path)
    gltf = pygltflib.GLTF2().load(str(path))
    written = gltf.materials[0]
    assert written.alphaMode == "MASK" and written.pbrMetallicRoughness.baseColorTexture is not None
    assert written.normalTexture is not None  # what plain viewers get
    material = load_scene(path).primitives[0].material
    assert material.base_color_texture is None and material.normal_texture is None
    assert material.alpha_mode == "OPAQUE"

    legacy = tmp_path / "legacy.glb"  # written before the mark: the names alone
    for texture in gltf.textures:
        texture.extras = {}
    gltf.save(str(legacy))
    material = load_scene(legacy).primitives[0].material
    assert material.base_color_texture is None and material.normal_texture is None

    # A texture of the user's named like the fallback, with extras and texels of its own (the
    # normal map's image: not the texels the material's fallback digest names).
    own = tmp_path / "own.glb"
    mask = gltf.textures[gltf.materials[0].pbrMetallicRoughness.baseColorTexture.index]
    mask.extras = {"author": "me"}
    mask.source = gltf.textures[gltf.materials[0].normalTexture.index].source
    gltf.save(str(own))
    kept = load_scene(own).primitives[0].material
    assert kept.base_color_texture is not None and kept.alpha_mode == "MASK"
    assert kept.normal_texture is None
