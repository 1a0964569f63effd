"""Floors, engraving and charts, the data side: ``bake --invert``, the schema's version 3
(``floor``, ``chartMap``), ``apply --floor``'s fallback for plain viewers, the chart map in the
asset, and the warning for a depth that cannot be meant. How a floor renders is tested with the
renderer (tests/test_render.py); nothing here renders."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pygltflib
import pytest
from scipy import ndimage

import extrutool
from extrutool.baking.charts import CHART_MAP_SIZE, chart_map
from extrutool.commands.main import main
from extrutool.core.errors import ExtrutoolWarning, InputError, UsageError
from extrutool.core.images import decode_image_bytes, write_image
from extrutool.demo import builtin
from extrutool.extrude.apply import document_from_meshes, smallest_extent
from extrutool.gltf.constants import NEAREST
from extrutool.gltf.document import load_document
from extrutool.gltf.extras import (
    ATLAS_SCHEMA_VERSION,
    EXTRAS_KEY,
    FLOOR_SCHEMA_VERSION,
    SCHEMA_VERSION,
    ExtrusionMaterial,
    material_from_extras,
)
from extrutool.gltf.mesh import SurfaceMesh
from extrutool.unwrap.options import UnwrapOptions

CLAMP_TO_EDGE = 33071  # GL's code, spelled out rather than read from the code under test


def _run(argv: list[str], capfd) -> tuple[int, str, str]:
    status = main(argv)
    captured = capfd.readouterr()
    return status, captured.out, captured.err


def _square_mask(size: int = 48) -> np.ndarray:
    mask = np.zeros((size, size), bool)
    mask[16:32, 12:36] = True
    return mask


def _image(gltf: pygltflib.GLTF2, blob: bytes, texture: int) -> np.ndarray:
    """A texture's pixels as stored (8-bit levels)."""
    view = gltf.bufferViews[gltf.images[gltf.textures[texture].source].bufferView]
    data = blob[(view.byteOffset or 0) : (view.byteOffset or 0) + view.byteLength]
    image = decode_image_bytes(data, ".png", "asset.glb")
    return np.rint(image.pixels * 255.0).astype(np.uint8)


def _load(path) -> tuple[pygltflib.GLTF2, bytes]:
    gltf = pygltflib.GLTF2().load(str(path))
    return gltf, gltf.binary_blob()


# bake --invert


def test_invert_bakes_the_exact_complement_of_the_thresholded_shape():
    rng = np.random.default_rng(7)
    grey = ndimage.gaussian_filter(rng.random((40, 56)), 2.0).astype(np.float32)
    grey = (grey - grey.min()) / (grey.max() - grey.min())  # smooth blobs over [0, 1]
    threshold = 0.45
    truth = ~(grey > threshold)  # the complement, thresholded here, not by bake
    emap = extrutool.bake(grey, threshold=threshold, method="exact", max_distance=8.0, invert=True)
    np.testing.assert_array_equal(emap.shape, truth)
    # The distances are the complement's: from each texel outside it to the nearest texel in it.
    expected = np.minimum(ndimage.distance_transform_edt(~truth), 8.0)
    np.testing.assert_allclose(emap.distance, expected, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0, atol=1e-5)
    assert emap.inverted and emap.metadata()["extrutool:inverted"] == "true"
    assert "extrutool:inverted" not in extrutool.bake(grey, threshold=threshold, method="exact").metadata()


def test_inverted_anti_aliased_input_keeps_its_outline_and_its_sub_pixel_distances():
    # A disk drawn with grey edges: auto picks the sub-pixel method, inverted or not.
    y, x = np.mgrid[0:64, 0:64] + 0.5
    radius = np.hypot(x - 32.0, y - 30.0)
    grey = np.clip(20.0 - radius + 0.5, 0.0, 1.0).astype(np.float32)  # the 0.5 level at radius 20
    plain = extrutool.bake(grey)
    inverted = extrutool.bake(grey, invert=True)
    assert plain.distance_method == inverted.distance_method == "subpixel"
    np.testing.assert_array_equal(inverted.shape, ~(grey > 0.5))
    # Outside the inverted shape (inside the disk) the distance is to the same circle the plain
    # map measures from outside: 20 - r, to within the sub-pixel method's allowance (0.25 texel).
    in_disk = ~inverted.shape
    assert np.abs(inverted.distance[in_disk] - (20.0 - radius[in_disk])).max() < 0.25
    assert np.isfinite(inverted.distance).all()


def test_inverting_an_empty_shape_gives_a_full_finite_map_and_a_full_one_an_error():
    with pytest.warns(ExtrutoolWarning, match="inverted every pixel is shape"):
        full = extrutool.bake(np.zeros((6, 9), np.float32), invert=True)
    assert full.shape.all() and full.inverted
    assert np.isfinite(full.distance).all() and (full.distance == 0).all()
    np.testing.assert_allclose(np.linalg.norm(full.gradient, axis=-1), 1.0)
    assert (full.to_rgba(8)[..., 3] == 255).all()
    with pytest.raises(InputError, match="inverted shape is empty"):
        extrutool.bake(np.ones((6, 9), bool), invert=True)


def test_bake_invert_from_the_command_line_writes_an_inverted_map(tmp_path, capfd):
    shape = tmp_path / "shape.png"
    write_image(np.where(_square_mask(), 255, 0).astype(np.uint8), shape)
    output = tmp_path / "map.png"
    assert _run(["bake", str(shape), "-o", str(output), "--invert"], capfd)[0] == 0
    loaded = extrutool.load_map(output)
    assert loaded.inverted
    np.testing.assert_array_equal(loaded.shape, ~_square_mask())
    assert not extrutool.load_map(_baked(tmp_path, _square_mask())).inverted


def _baked(folder, mask: np.ndarray, invert: bool = False):
    path = folder / ("inverted.png" if invert else "map.png")
    extrutool.save_map(extrutool.bake(mask, invert=invert), path)
    return path


# The schema: version 3 only where a floor or a chart map is


def _fields(**changes) -> dict:
    """A version-1 material written out by hand (not by the code under test)."""
    fields = {
        "version": 1,
        "extrusionMap": {"index": 0, "texCoord": 0},
        "depth": 0.05,
        "maxDistance": 64.0,
        "mapSize": [16, 8],
        "distanceMethod": "exact",
        "tiles": [1.0, 1.0],
        "tileable": False,
        "maxSteps": 64,
        "outward": 0.0,
    }
    fields.update(changes)
    return {EXTRAS_KEY: fields}


def test_floor_and_chart_map_round_trip_in_version_3_only():
    plain = ExtrusionMaterial(depth=0.05, max_distance=64.0, map_size=(16, 8))
    assert plain.to_extras(0)["version"] == SCHEMA_VERSION == 1
    assert "floor" not in plain.to_extras(0) and "chartMap" not in plain.to_extras(0)
    tile = ExtrusionMaterial(depth=0.05, max_distance=64.0, map_size=(16, 8), map_region=(4, 4, 16, 8))
    assert tile.to_extras(0)["version"] == ATLAS_SCHEMA_VERSION == 2

    floor = ExtrusionMaterial(depth=0.05, max_distance=64.0, map_size=(16, 8), floor=True)
    written = floor.to_extras(0)
    assert written["version"] == FLOOR_SCHEMA_VERSION == 3 and written["floor"] is True
    assert "chartMap" not in written
    read = material_from_extras({EXTRAS_KEY: written}, "a.glb")
    assert read[:3] == (floor, 0, None)

    charted = plain.to_extras(0, chart_texture_index=5)
    assert charted["version"] == 3 and charted["floor"] is False and charted["chartMap"] == {"index": 5}
    assert material_from_extras({EXTRAS_KEY: charted}, "a.glb")[:3] == (plain, 0, 5)

    both = ExtrusionMaterial(depth=0.05, max_distance=64.0, map_size=(16, 8), map_region=(4, 4, 16, 8), floor=True)
    written = both.to_extras(2, chart_texture_index=3)
    assert written["version"] == 3 and written["mapRegion"] == [4, 4, 16, 8]
    assert material_from_extras({EXTRAS_KEY: written}, "a.glb")[:3] == (both, 2, 3)


def test_version_1_and_2_documents_written_by_hand_still_read():
    read = material_from_extras(_fields(), "a.glb")
    assert read.material.floor is False and read.chart_texture is None and read.map_texture == 0
    read = material_from_extras(_fields(version=2, mapRegion=[1, 2, 16, 8]), "a.glb")
    assert read.material.map_region == (1, 2, 16, 8) and not read.material.floor and read.chart_texture is None
    hand_v3 = _fields(version=3, floor=True, chartMap={"index": 4})
    assert material_from_extras(hand_v3, "a.glb").material.floor
    assert material_from_extras(hand_v3, "a.glb").chart_texture == 4


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"floor": True}, "floor needs schema version 3"),
        ({"version": 2, "mapRegion": [0, 0, 16, 8], "floor": False}, "floor needs schema version 3"),
        ({"chartMap": {"index": 1}}, "chartMap needs schema version 3"),
        ({"version": 2, "mapRegion": [0, 0, 16, 8], "chartMap": {"index": 1}}, "chartMap needs schema version 3"),
        ({"version": 3}, "missing field floor"),
        ({"version": 3, "floor": "yes"}, "floor must be true or false"),
        ({"version": 3, "floor": 1}, "floor must be true or false"),
        ({"version": 3, "floor": True, "chartMap": 2}, "chartMap.index must be a texture index"),
        ({"version": 3, "floor": True, "chartMap": {"index": -1}}, "chartMap.index must be a texture index"),
        ({"version": 3, "floor": True, "chartMap": {}}, "chartMap.index must be a texture index"),
        ({"version": 3, "floor": True, "mapRegion": [0, 0]}, "mapRegion must be"),
        ({"version": 4, "floor": True}, "schema version 4 is newer than this extrutool reads"),
    ],
)
def test_bad_floor_and_chart_fields_are_clear_errors(changes, message):
    with pytest.raises(InputError, match=message) as raised:
        material_from_extras(_fields(**changes), "asset.glb", "stone")
    assert "asset.glb" in str(raised.value) and "'stone'" in str(raised.value)


# apply --floor: what plain viewers see


def test_apply_floor_writes_an_opaque_surface_with_the_rims_in_its_normal_map(tmp_path, capfd):
    mesh = tmp_path / "quad.obj"
    builtin.write_obj(builtin.quad(), mesh)
    inverted = _baked(tmp_path, _square_mask(), invert=True)
    asset = tmp_path / "engraved.glb"
    argv = ["apply", str(mesh), "-m", str(inverted), "-o", str(asset), "--depth", "0.05", "--floor"]
    status, _, err = _run(argv, capfd)
    assert status == 0 and err == ""
    gltf, blob = _load(asset)
    (material,) = gltf.materials
    assert material.alphaMode == "OPAQUE" and material.pbrMetallicRoughness.baseColorTexture is None
    assert "shape mask" not in [texture.name for texture in gltf.textures]
    extras = material.extras[EXTRAS_KEY]
    assert extras["version"] == 3 and extras["floor"] is True and "chartMap" not in extras

    # The engraving's rims: the surface round the cut rounds down into it. Just left of the cut
    # square (columns 12..35, rows 16..31) the normal leans right (+u), just right of it left,
    # just above it down the image (+v, glTF's -Y), and far from it the normal is straight up.
    normals = _image(gltf, blob, material.normalTexture.index)[..., :3].astype(float) / 255.0 * 2.0 - 1.0
    assert normals[24, 11, 0] > 0.3 and normals[24, 36, 0] < -0.3
    assert normals[15, 24, 1] < -0.3 and normals[32, 24, 1] > 0.3
    np.testing.assert_allclose(normals[2, 2], (0.0, 0.0, 1.0), atol=0.01)

    # Embossed (the same shape, not inverted) on the same floor: the shape's own top rounds down.
    embossed = tmp_path / "embossed.glb"
    argv = ["apply", str(mesh), "-m", str(_baked(tmp_path, _square_mask())), "-o", str(embossed)]
    assert _run([*argv, "--depth", "0.05", "--floor"], capfd)[0] == 0
    gltf, blob = _load(embossed)
    normals = _image(gltf, blob, gltf.materials[0].normalTexture.index)[..., :3].astype(float) / 255.0 * 2.0 - 1.0
    assert normals[24, 12, 0] < -0.3 and normals[24, 35, 0] > 0.3
    assert gltf.materials[0].alphaMode == "OPAQUE"


def test_without_a_floor_the_fallback_is_still_the_shape_as_a_mask(tmp_path):
    asset = extrutool.apply(builtin.quad(), extrutool.bake(_square_mask()), depth=0.05)
    path = extrutool.save_asset(asset, tmp_path / "masked.glb")
    gltf, blob = _load(path)
    material = gltf.materials[0]
    assert material.alphaMode == "MASK" and material.extras[EXTRAS_KEY]["version"] == 1
    mask = _image(gltf, blob, material.pbrMetallicRoughness.baseColorTexture.index)
    np.testing.assert_array_equal(mask[..., 3] == 255, _square_mask())


def test_a_floor_keeps_the_materials_own_base_colour_texture_without_a_warning(tmp_path):
    document = document_from_meshes([builtin.quad()])
    gltf = document.gltf
    texture_image = document.add_png(np.full((4, 4, 4), (200, 30, 30, 255), np.uint8), "paint")
    gltf.samplers.append(pygltflib.Sampler())
    gltf.textures.append(pygltflib.Texture(source=texture_image, sampler=0))
    gltf.materials.append(
        pygltflib.Material(
            name="paint",
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorTexture=pygltflib.TextureInfo(index=0)),
        )
    )
    gltf.meshes[0].primitives[0].material = 0
    source = tmp_path / "painted.glb"
    source.write_bytes(document.to_glb())
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrutoolWarning)
        asset = extrutool.apply(source, extrutool.bake(_square_mask()), depth=0.05, floor=True)
    gltf, _ = _load(extrutool.save_asset(asset, tmp_path / "floored.glb"))
    material = gltf.materials[0]
    assert material.pbrMetallicRoughness.baseColorTexture.index == 0 and material.alphaMode == "OPAQUE"


# The depth plausibility warning


def test_an_implausible_depth_warns_on_one_line_naming_both_numbers(tmp_path, capfd):
    mesh = tmp_path / "quad.obj"
    builtin.write_obj(builtin.quad(2.0, 0.5), mesh)  # flat: its extents are 2, 0.5 and 0
    extrusion_map = _baked(tmp_path, _square_mask())
    argv = ["apply", str(mesh), "-m", str(extrusion_map), "-o", str(tmp_path / "deep.glb")]
    status, _, err = _run([*argv, "--depth", "0.2"], capfd)
    lines = err.strip().splitlines()
    assert status == 0 and (tmp_path / "deep.glb").exists() and len(lines) == 1
    assert lines[0].startswith("extrutool: warning: ")
    assert "depth 0.2 is more than a quarter" in lines[0] and "(0.5 m)" in lines[0]
    status, _, err = _run([*argv, "--depth", "0.1"], capfd)  # below 0.5 / 4: sane
    assert status == 0 and err == ""


def test_the_extent_is_measured_in_world_space_after_node_transforms(tmp_path):
    document = document_from_meshes([builtin.quad(1.0, 1.0)])
    document.gltf.nodes[0].scale = [0.1, 0.1, 0.1]
    source = tmp_path / "small.glb"
    source.write_bytes(document.to_glb())
    assert smallest_extent(load_document(source)) == pytest.approx(0.1)
    emap = extrutool.bake(_square_mask())
    # 0.05 m is sane on the quad's own 1 m, not on the 0.1 m it is drawn at.
    with pytest.warns(ExtrutoolWarning, match=r"depth 0\.05 is more than a quarter .*\(0\.1 m\)"):
        extrutool.apply(source, emap, depth=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrutoolWarning)
        extrutool.apply(builtin.quad(1.0, 1.0), emap, depth=0.05)
        extrutool.apply(source, emap, depth=0.02)


def test_the_extent_counts_only_the_targeted_materials(tmp_path):
    big, small = builtin.quad(4.0, 4.0), builtin.box(0.2)
    document = document_from_meshes([big, small])
    gltf = document.gltf
    gltf.materials = [pygltflib.Material(name="wall"), pygltflib.Material(name="knob")]
    gltf.meshes[0].primitives[0].material, gltf.meshes[1].primitives[0].material = 0, 1
    assert smallest_extent(document, ["wall"]) == pytest.approx(4.0)  # flat: its z side is left out
    assert smallest_extent(document, ["knob"]) == pytest.approx(0.2)
    # Both: the union's box is 4 x 4 x 0.2 (the knob sits in the wall's plane), so 0.2.
    assert smallest_extent(document) == pytest.approx(0.2)


# Chart maps


@pytest.fixture(scope="module")
def cube_obj(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cube")
    mesh = folder / "cube.obj"
    builtin.write_obj(builtin.box(), mesh)
    extrusion_map = folder / "map.png"
    extrutool.save_map(extrutool.bake(_square_mask()), extrusion_map)
    return mesh, extrusion_map


def test_an_unwrapped_cube_carries_the_chart_map_of_its_uvs(tmp_path, capfd, cube_obj):
    mesh, extrusion_map = cube_obj
    asset = tmp_path / "cube.glb"
    argv = ["apply", str(mesh), "-m", str(extrusion_map), "-o", str(asset), "--depth", "0.05", "--unwrap"]
    assert _run(argv, capfd)[0] == 0
    gltf, blob = _load(asset)
    (material,) = gltf.materials
    extras = material.extras[EXTRAS_KEY]
    assert extras["version"] == 3 and extras["floor"] is False
    texture = gltf.textures[extras["chartMap"]["index"]]
    sampler = gltf.samplers[texture.sampler]
    assert (sampler.magFilter, sampler.minFilter) == (NEAREST, NEAREST)
    assert (sampler.wrapS, sampler.wrapT) == (CLAMP_TO_EDGE, CLAMP_TO_EDGE)
    stored = _image(gltf, blob, extras["chartMap"]["index"])
    # What is stored is the chart map of the UV set the extrusion reads, as written.
    document = load_document(asset)
    (primitive,) = document.gltf.meshes[0].primitives
    uv_set = extras["extrusionMap"]["texCoord"]
    uvs = document.reader().accessor(getattr(primitive.attributes, f"TEXCOORD_{uv_set}"), ("VEC2",))
    triangles = document.reader().accessor(primitive.indices, ("SCALAR",)).reshape(-1, 3).astype(np.int64)
    expected = chart_map(uvs.astype(np.float64), triangles, CHART_MAP_SIZE)
    assert expected is not None and stored.shape == (CHART_MAP_SIZE, CHART_MAP_SIZE, 4)
    np.testing.assert_array_equal(stored, expected)
    labels = stored[..., 0].astype(int) + 256 * stored[..., 1].astype(int)
    assert len(np.unique(labels[labels > 0])) >= 2  # a cube unwraps into several charts
    # The preview reads it back as the primitive's chart map.
    (drawn,) = extrutool.load_scene(asset).primitives
    np.testing.assert_array_equal(drawn.chart_pixels, stored)

    # --charts off: the same asset without one, and back in version 1.
    plain = tmp_path / "cube-off.glb"
    assert _run([*argv[:5], str(plain), *argv[6:], "--charts", "off"], capfd)[0] == 0
    gltf, _ = _load(plain)
    assert gltf.materials[0].extras[EXTRAS_KEY]["version"] == 1
    assert "chart map" not in [t.name for t in gltf.textures]


def test_a_plain_quad_gets_no_chart_map_and_charts_on_names_it(tmp_path, capfd):
    mesh = tmp_path / "quad.obj"
    builtin.write_obj(builtin.quad(), mesh)
    extrusion_map = _baked(tmp_path, _square_mask())
    argv = ["apply", str(mesh), "-m", str(extrusion_map), "-o", str(tmp_path / "quad.glb"), "--depth", "0.05"]
    assert _run(argv, capfd)[0] == 0
    gltf, _ = _load(tmp_path / "quad.glb")
    assert "chartMap" not in gltf.materials[0].extras[EXTRAS_KEY]
    assert "chart map" not in [t.name for t in gltf.textures]
    status, _, err = _run([*argv[:5], str(tmp_path / "on.glb"), *argv[6:], "--charts", "on"], capfd)
    assert status == 2 and not (tmp_path / "on.glb").exists()
    (line,) = err.strip().splitlines()
    assert "primitive" in line and "/0" in line and "not an atlas of non-overlapping charts" in line


def _two_chart_mesh(name: str, shift: float = 0.0, uv_shift: float = 0.0) -> SurfaceMesh:
    """Two separate quads (side by side in x, moved ``shift`` along y), each its own UV chart:
    one in the square's left part, one in its right (both moved ``uv_shift`` down in v)."""
    positions, uvs, indices = [], [], []
    for number, (x, u) in enumerate(((0.0, 0.05), (1.5, 0.55))):
        positions += [(x, shift, 0.0), (x + 1, shift, 0.0), (x + 1, shift - 1, 0.0), (x, shift - 1, 0.0)]
        uvs += [(u, 0.05 + uv_shift), (u + 0.4, 0.05 + uv_shift), (u + 0.4, 0.45 + uv_shift), (u, 0.45 + uv_shift)]
        indices += [(4 * number, 4 * number + 3, 4 * number + 2), (4 * number, 4 * number + 2, 4 * number + 1)]
    count = len(positions)
    return SurfaceMesh(
        np.array(positions, np.float32),
        np.tile(np.float32([0, 0, 1]), (count, 1)),
        np.array(uvs, np.float32),
        np.array(indices, np.uint32),
        name,
    )


def test_primitives_sharing_a_material_share_one_chart_map_only_if_their_charts_do_not_overlap():
    emap = extrutool.bake(_square_mask())
    # Each primitive alone is an atlas of two charts; with the second's charts moved down the
    # square the four do not overlap, and the material gets one chart map of all of them.
    apart = extrutool.apply([_two_chart_mesh("a"), _two_chart_mesh("b", -2.0, 0.5)], emap, depth=0.05)
    gltf = pygltflib.GLTF2().load_from_bytes(extrutool.asset_to_glb(apart))
    extras = gltf.materials[0].extras[EXTRAS_KEY]
    stored = _image(gltf, gltf.binary_blob(), extras["chartMap"]["index"])
    labels = stored[..., 0].astype(int) + 256 * stored[..., 1].astype(int)
    assert len(np.unique(labels[labels > 0])) == 4
    # The layout again, moved a little down: each alone is an atlas, together they overlap.
    stacked = [_two_chart_mesh("a"), _two_chart_mesh("b", -2.0, 0.2)]
    with pytest.warns(ExtrutoolWarning, match="primitives a/0, b/0 overlap one another"):
        asset = extrutool.apply(stacked, emap, depth=0.05)
    gltf = pygltflib.GLTF2().load_from_bytes(extrutool.asset_to_glb(asset))
    assert "chartMap" not in gltf.materials[0].extras[EXTRAS_KEY]
    with pytest.raises(UsageError, match="overlap one another"):
        extrutool.apply(stacked, emap, depth=0.05, charts="on")


def test_the_library_refuses_an_unknown_charts_mode():
    with pytest.raises(UsageError, match="charts must be one of auto, on, off"):
        extrutool.apply(builtin.quad(), extrutool.bake(_square_mask()), depth=0.05, charts="maybe")


def test_changing_charts_on_an_applied_asset_encodes_it_afresh(cube_obj):
    mesh, extrusion_map = cube_obj
    asset = extrutool.apply(mesh, extrusion_map, depth=0.05, unwrap=UnwrapOptions())
    off = dataclasses.replace(asset, charts="off")
    with_chart = pygltflib.GLTF2().load_from_bytes(extrutool.asset_to_glb(asset))
    without = pygltflib.GLTF2().load_from_bytes(extrutool.asset_to_glb(off))
    assert "chartMap" in with_chart.materials[0].extras[EXTRAS_KEY]
    assert "chartMap" not in without.materials[0].extras[EXTRAS_KEY]


def test_a_chart_map_that_is_not_rgba_is_refused_on_read(tmp_path):
    asset = extrutool.apply(builtin.quad(), extrutool.bake(_square_mask()), depth=0.05)
    gltf = pygltflib.GLTF2().load_from_bytes(extrutool.asset_to_glb(asset))
    extras = gltf.materials[0].extras[EXTRAS_KEY]
    # Point the chart map at the RGB normal map: a renumbered texture, say.
    gltf.materials[0].extras[EXTRAS_KEY] = {**extras, "version": 3, "floor": False, "chartMap": {"index": 2}}
    assert gltf.textures[2].name == "shape normals"
    path = tmp_path / "renumbered.glb"
    gltf.save_binary(str(path))
    with pytest.raises(InputError, match="chart map must be an 8-bit RGBA image"):
        extrutool.load_scene(path)


def test_a_floor_on_atlas_tiles_keeps_their_regions_in_version_3(tmp_path):
    document = document_from_meshes([builtin.quad(), builtin.quad(0.5, 0.5)])
    gltf = document.gltf
    gltf.materials = [pygltflib.Material(name="left"), pygltflib.Material(name="right")]
    gltf.meshes[0].primitives[0].material, gltf.meshes[1].primitives[0].material = 0, 1
    source = tmp_path / "two.glb"
    source.write_bytes(document.to_glb())
    wide = np.zeros((24, 40), bool)
    wide[6:18, 8:30] = True
    atlas = extrutool.pack_atlas({"square": extrutool.bake(_square_mask()), "wide": extrutool.bake(wide)})
    asset = extrutool.apply(source, atlas, depth=0.02, materials={"left": "square", "right": "wide"}, floor=True)
    path = extrutool.save_asset(asset, tmp_path / "floored-atlas.glb")
    gltf, _ = _load(path)
    assert "shape mask" not in [t.name for t in gltf.textures]
    for material, tile in zip(gltf.materials, ("square", "wide"), strict=True):
        extras = material.extras[EXTRAS_KEY]
        assert extras["version"] == 3 and extras["floor"] is True
        assert tuple(extras["mapRegion"]) == atlas.regions[tile] and material.alphaMode == "OPAQUE"
    regions = {p.extrusion.map_region for p in extrutool.load_scene(path).primitives}
    assert regions == set(atlas.regions.values())
