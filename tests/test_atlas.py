"""Several maps in one texture: packing, the file, and assets whose materials share it."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest

import extrutool
from extrutool.baking.atlas import load_atlas, pack_atlas, save_atlas
from extrutool.commands.main import main
from extrutool.demo import builtin
from extrutool.gltf.extras import EXTRAS_KEY, material_from_extras

from . import procedural


@pytest.fixture(scope="module")
def maps():
    square = np.zeros((64, 64), bool)
    square[16:48, 16:48] = True
    rows, cols = np.mgrid[:48, :80]
    disk = (rows - 24) ** 2 + (cols - 40) ** 2 < 15**2
    sheet = builtin.rasterize(builtin.shape_sheet(), 128, 128)
    return {"square": extrutool.bake(square), "disk": extrutool.bake(disk), "sheet": extrutool.bake(sheet)}


def test_tiles_are_placed_whole_and_padded_by_their_own_edges(maps):
    atlas = pack_atlas(maps, padding=4)
    rgba = atlas.rgba(8)
    assert rgba.shape[:2] == (atlas.size[1], atlas.size[0])
    taken = np.zeros(rgba.shape[:2], int)
    for name, (x, y, w, h) in atlas.regions.items():
        np.testing.assert_array_equal(rgba[y : y + h, x : x + w], maps[name].to_rgba(8))
        padded = np.pad(maps[name].to_rgba(8), [(4, 4), (4, 4), (0, 0)], mode="edge")
        np.testing.assert_array_equal(rgba[y - 4 : y + h + 4, x - 4 : x + w + 4], padded)
        taken[y - 4 : y + h + 4, x - 4 : x + w + 4] += 1
    assert taken.max() == 1, "tiles (with their padding) overlap"


def test_atlas_file_round_trip_gives_each_map_back(tmp_path, maps):
    path = save_atlas(pack_atlas(maps), tmp_path / "atlas.png")
    loaded = load_atlas(path)
    assert list(loaded.maps) == list(maps)
    for name, emap in maps.items():
        np.testing.assert_array_equal(loaded.maps[name].to_rgba(8), emap.to_rgba(8))  # no distance crosses a border
        assert loaded.maps[name].max_distance == emap.max_distance
    with pytest.raises(extrutool.InputError, match="atlas of several maps"):
        extrutool.load_map(path)


def test_materials_sharing_an_atlas_render_as_with_their_own_maps(gl, tmp_path, maps, gltf_validator):
    source = procedural.rich_asset(tmp_path / "rich.glb")
    atlas_asset = tmp_path / "atlas.glb"
    assignment = {"panel": "sheet", "painted": "disk"}
    extrutool.save_asset(extrutool.apply(source, pack_atlas(maps), depth=0.05, materials=assignment), atlas_asset)
    separate = tmp_path / "separate-1.glb"
    extrutool.save_asset(extrutool.apply(source, maps["sheet"], depth=0.05, materials=["panel"]), separate)
    both = tmp_path / "separate-2.glb"
    extrutool.save_asset(extrutool.apply(separate, maps["disk"], depth=0.05, materials=["painted"]), both)

    gltf = pygltflib.GLTF2().load(str(atlas_asset))
    map_textures = {m.extras[EXTRAS_KEY]["extrusionMap"]["index"] for m in gltf.materials}
    assert len(map_textures) == 1, "the materials must share one extrusion texture"
    camera = extrutool.Camera((0.8, -1.2, 1.8), (0.7, 0.3, -1.0), (0.0, 1.0, 0.0), fov_deg=45.0)
    shared = extrutool.preview(atlas_asset, size=(160, 160), camera=camera)
    apart = extrutool.preview(both, size=(160, 160), camera=camera)
    assert shared[..., 3].any()
    np.testing.assert_array_equal(shared, apart)


def test_fallback_textures_address_each_materials_tile(tmp_path, maps):
    atlas = pack_atlas(maps)
    source = procedural.rich_asset(tmp_path / "rich.glb")
    output = tmp_path / "atlas.glb"
    extrutool.save_asset(extrutool.apply(source, atlas, depth=0.05, materials={"panel": "square"}), output)
    gltf = pygltflib.GLTF2().load(str(output))
    panel = next(m for m in gltf.materials if m.name == "panel")
    info = panel.pbrMetallicRoughness.baseColorTexture
    transform = info.extensions["KHR_texture_transform"]
    assert panel.extras[EXTRAS_KEY]["version"] == 2 and panel.extras[EXTRAS_KEY]["mapRegion"] == list(
        atlas.regions["square"]
    )
    from extrutool.gltf.reader import GltfReader

    reader = GltfReader(gltf, output, gltf.binary_blob())
    mask = reader.texture_pixels(info.index)[..., 3] > 127
    height, width = mask.shape
    # A material's UV (u, v) lands at offset + (u, v) * scale of the atlas: the tile's own texel.
    tile = maps["square"].shape
    rows, cols = np.mgrid[: tile.shape[0], : tile.shape[1]]
    u, v = (cols + 0.5) / tile.shape[1], (rows + 0.5) / tile.shape[0]
    atlas_u = transform["offset"][0] + u * transform["scale"][0]
    atlas_v = transform["offset"][1] + v * transform["scale"][1]
    np.testing.assert_array_equal(mask[(atlas_v * height).astype(int), (atlas_u * width).astype(int)], tile)
    assert panel.normalTexture.extensions["KHR_texture_transform"] == transform


def test_atlas_mistakes_are_one_clear_line(tmp_path, maps, capfd):
    atlas_path = save_atlas(pack_atlas(maps), tmp_path / "atlas.png")
    source = procedural.rich_asset(tmp_path / "rich.glb")
    argv = ["apply", str(source), "-m", str(atlas_path), "-o", str(tmp_path / "x.glb"), "--depth", "0.05"]
    for extra, message in (
        ([], "give each material its tile"),
        (["--material", "panel=nope"], "the atlas has no tile 'nope'"),
        (["--material", "panel=disk", "--tiles", "2,2"], "an atlas tile cannot repeat"),
        (["--material", "panel=disk", "--material", "painted"], "every --material as NAME"),
    ):
        assert main([*argv, *extra]) == 2
        err = capfd.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "x.glb").exists()
    shapes = [tmp_path / "a.png", tmp_path / "b.png"]
    for path in shapes:
        extrutool.core.images.write_image(np.pad(np.full((8, 8), 255, np.uint8), 8), path)
    assert main(["bake", *map(str, shapes), "-o", str(tmp_path / "two.png")]) == 0
    assert set(load_atlas(tmp_path / "two.png").maps) == {"a", "b"}
    assert main(["bake", str(shapes[0]), str(shapes[0]), "-o", str(tmp_path / "dup.png")]) == 2
    assert "given twice" in capfd.readouterr().err


def test_schema_version_2_carries_the_region_and_only_it(tmp_path):
    base = {
        "extrusionMap": {"index": 0, "texCoord": 0},
        "depth": 0.1,
        "maxDistance": 64.0,
        "mapSize": [16, 8],
        "distanceMethod": "exact",
        "tiles": [1.0, 1.0],
        "tileable": False,
        "maxSteps": 64,
        "outward": 0.0,
    }
    material = material_from_extras({EXTRAS_KEY: {**base, "version": 2, "mapRegion": [4, 4, 16, 8]}}, "x.glb").material
    assert material.map_region == (4, 4, 16, 8)
    with pytest.raises(extrutool.InputError, match="mapRegion must be"):
        material_from_extras({EXTRAS_KEY: {**base, "version": 2}}, "x.glb")
    with pytest.raises(extrutool.InputError, match="needs schema version 2"):
        material_from_extras({EXTRAS_KEY: {**base, "version": 1, "mapRegion": [4, 4, 16, 8]}}, "x.glb")
    with pytest.raises(extrutool.InputError, match="map's size"):
        material_from_extras({EXTRAS_KEY: {**base, "version": 2, "mapRegion": [4, 4, 8, 8]}}, "x.glb")
