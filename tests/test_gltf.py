"""glTF out and back: Khronos validator, other readers, the extras schema, input formats."""

from __future__ import annotations

import copy
import json
import re

import numpy as np
import pygltflib
import pytest
import trimesh

import extrutool
from extrutool.core.errors import InputError
from extrutool.demo import builtin
from extrutool.gltf.extras import EXTRAS_KEY, SCHEMA_VERSION, material_from_extras

from .conftest import assert_valid_gltf, deliberately_invalid


@pytest.fixture(scope="module")
def emap():
    return extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 128, 128))


@pytest.mark.parametrize("tiles", [(1.0, 1.0), (4.0, 2.0)])
def test_written_asset_passes_the_khronos_validator(tmp_path, emap, gltf_validator, tiles):
    path = tmp_path / "crate.glb"
    extrutool.save_asset(extrutool.apply(builtin.box(), emap, depth=0.05, tiles=tiles), path)
    report = gltf_validator(path)
    assert_valid_gltf(report)
    # The only remark: the extrusion map texture is referenced from extras, which the validator cannot see.
    assert [m["code"] for m in report["issues"]["messages"]] == ["UNUSED_OBJECT"]


def test_other_readers_get_the_same_geometry_and_extras(tmp_path, emap):
    mesh = builtin.box()
    path = tmp_path / "crate.glb"
    asset = extrutool.apply(mesh, emap, depth=0.05, tiles=(2.0, 3.0))
    extrutool.save_asset(asset, path)

    loaded = trimesh.load(path, force="mesh", process=False)
    np.testing.assert_allclose(loaded.vertices, mesh.positions, atol=1e-6)
    np.testing.assert_array_equal(loaded.faces, mesh.indices)
    np.testing.assert_allclose(loaded.visual.uv[:, 1], 1.0 - mesh.uvs[:, 1], atol=1e-6)  # trimesh flips v

    gltf = pygltflib.GLTF2().load(str(path))
    extras = gltf.materials[0].extras[EXTRAS_KEY]
    map_texture = extras["extrusionMap"]["index"]
    assert gltf.textures[map_texture].name == "extrusion map"
    digest, fallbacks = extras["extrusionMap"]["digest"], extras["fallbacks"]
    assert extras == asset.material.to_extras(map_texture_index=map_texture, map_digest=digest, fallbacks=fallbacks)
    assert set(fallbacks) == {"baseColorTexture", "normalTexture"}
    assert extras["version"] == SCHEMA_VERSION and extras["tiles"] == [2.0, 3.0]
    transform = gltf.materials[0].pbrMetallicRoughness.baseColorTexture.extensions["KHR_texture_transform"]
    assert transform == {"scale": [2.0, 3.0]}
    assert gltf.materials[0].alphaMode == "MASK"


def test_scene_round_trip_keeps_map_levels_and_material(tmp_path, emap):
    path = tmp_path / "quad.glb"
    quad = builtin.quad(2.0, 1.0)
    asset = extrutool.apply(quad, emap, depth=0.1)
    extrutool.save_asset(asset, path)
    (primitive,) = extrutool.load_scene(path).primitives
    assert primitive.extrusion == asset.material
    np.testing.assert_array_equal(primitive.map_pixels, emap.to_rgba(8))
    np.testing.assert_allclose(primitive.mesh.positions, quad.positions)


def test_obj_uvs_are_converted_to_the_gltf_convention(tmp_path):
    path = tmp_path / "quad.obj"
    builtin.write_obj(builtin.quad(), path)  # writes v_obj = 1 - v_gltf
    (mesh,) = extrutool.load_mesh(path)
    np.testing.assert_allclose(mesh.uvs, builtin.quad().uvs, atol=1e-6)


def test_node_transforms_are_applied(tmp_path):
    scene = trimesh.Scene()
    quad = builtin.quad()
    geometry = trimesh.Trimesh(quad.positions, quad.indices, process=False)
    geometry.visual = trimesh.visual.TextureVisuals(uv=np.column_stack([quad.uvs[:, 0], 1 - quad.uvs[:, 1]]))
    scene.add_geometry(geometry, transform=trimesh.transformations.translation_matrix((0.0, 0.0, 3.0)))
    path = tmp_path / "moved.glb"
    scene.export(path)
    (mesh,) = extrutool.load_mesh(path)
    np.testing.assert_allclose(mesh.positions[:, 2], 3.0, atol=1e-6)


def _extras(asset) -> dict:
    return {EXTRAS_KEY: asset.material.to_extras(map_texture_index=1)}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(version=4), "newer than this extrutool reads"),
        (lambda d: d.update(version="1"), "unsupported schema version"),
        (lambda d: d.pop("depth"), "missing field"),
        (lambda d: d.update(depth=-1.0), "depth must be a positive"),
        (lambda d: d.update(tiles=[1.0]), "tiles must be"),
        (lambda d: d.update(maxSteps=100000), "maxSteps must be between"),
        (lambda d: d["extrusionMap"].update(index=-1), "texture index"),
        (lambda d: d.update(tileable="yes"), "tileable"),
        (lambda d: d.update(outward=-1.0), "outward must be at least 0"),
        (lambda d: d.update(outward=1e6), "below maxDistance"),
        (lambda d: d.pop("outward"), "missing field"),
    ],
)
def test_extras_are_validated_on_read(emap, change, message):
    extras = _extras(extrutool.apply(builtin.quad(), emap, depth=0.1))
    changed = copy.deepcopy(extras)
    change(changed[EXTRAS_KEY])
    with pytest.raises(InputError, match=message):
        material_from_extras(changed, "asset.glb", "m")
    assert material_from_extras(extras, "asset.glb", "m") is not None


def test_asset_requiring_an_unknown_extension_is_refused(tmp_path, emap):
    path = tmp_path / "asset.glb"
    extrutool.save_asset(extrutool.apply(builtin.quad(), emap, depth=0.1), path)
    gltf = pygltflib.GLTF2().load(str(path))
    gltf.extensionsUsed = ["EXT_from_the_future"]
    gltf.extensionsRequired = ["EXT_from_the_future"]
    bad = tmp_path / "future.glb"
    gltf.save_binary(str(bad))
    with pytest.raises(InputError, match="EXT_from_the_future"):
        extrutool.load_scene(bad)


def test_plain_gltf_text_with_embedded_buffer_renders(gl, tmp_path, emap):
    """A .gltf (JSON, data: URI buffers) from another tool loads and previews as a plain surface."""
    box = builtin.box()
    geometry = trimesh.Trimesh(box.positions, box.indices, process=False)
    path = tmp_path / "plain.gltf"
    path.write_text(
        json.dumps(json.loads(trimesh.exchange.gltf.export_gltf(geometry, embed_buffers=True)["model.gltf"]))
    )
    rgba = extrutool.preview(path, size=(64, 64))
    assert (rgba[..., 3] > 0).mean() > 0.2 and rgba[0, 0, 3] == 0


def test_the_assets_own_cameras_by_name(tmp_path):
    """Perspective camera nodes become named views in world space (looking down the node's -Z,
    +Y up, yfov in radians); ones the preview cannot use are refused only when asked for."""
    from extrutool.core.errors import UsageError
    from extrutool.render.preview import named_views

    path = tmp_path / "cameras.glb"
    extrutool.save_asset(
        extrutool.apply(builtin.quad(), extrutool.bake(builtin.shape_sheet_image(32)), depth=0.05), path
    )
    gltf = pygltflib.GLTF2().load(str(path))
    gltf.cameras = [
        pygltflib.Camera(type="perspective", perspective=pygltflib.Perspective(yfov=0.6, znear=0.1, zfar=50.0)),
        pygltflib.Camera(type="orthographic", orthographic=pygltflib.Orthographic(xmag=1, ymag=1, znear=0, zfar=9)),
        pygltflib.Camera(type="perspective", perspective=pygltflib.Perspective(yfov=45.0, znear=0.1)),  # degrees
    ]
    turn = [0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]  # 90 degrees about +Y: looks down -X
    parent = pygltflib.Node(translation=[0.0, 1.0, 0.0], children=[len(gltf.nodes) + 1])
    gltf.nodes += [
        parent,
        pygltflib.Node(name="side", camera=0, translation=[2.0, 0.0, 0.0], rotation=turn),
        pygltflib.Node(name="plan", camera=1),
        pygltflib.Node(name="wide", camera=2, translation=[0.0, 0.0, 3.0]),
    ]
    gltf.scenes[0].nodes += [len(gltf.nodes) - 4, len(gltf.nodes) - 2, len(gltf.nodes) - 1]
    gltf.save_binary(str(deliberately_invalid(path)))  # a yfov of 45 radians: the validator warns

    scene = extrutool.load_scene(path)  # the unusable cameras do not stop the asset rendering
    side = scene.cameras["side"]
    np.testing.assert_allclose(side.eye, (2.0, 1.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(np.subtract(side.target, side.eye), (-1.0, 0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(side.up, (0.0, 1.0, 0.0), atol=1e-9)
    assert side.fov_deg == pytest.approx(np.degrees(0.6)) and (side.near, side.far) == (0.1, 50.0)
    assert named_views(scene, ["side"])["side"] == side
    for name, problem in (("plan", "orthographic"), ("wide", "yfov 45.0")):
        with pytest.raises(UsageError, match=problem):
            named_views(scene, name)
    with pytest.raises(UsageError, match="the asset's cameras: side; standard views: three-quarter"):
        named_views(scene, "villain")


def test_standard_views_frame_the_asset_and_turned_cameras_keep_their_distance():
    from extrutool.core.camera import STANDARD_VIEWS, standard_view

    bounds = np.array([[-1.0, -0.5, -0.2], [3.0, 1.5, 0.4]])
    corners = np.array([[x, y, z, 1.0] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]])
    for name, (direction, _) in STANDARD_VIEWS.items():
        camera = standard_view(name, bounds, 1.5).with_clip_planes(bounds)
        clip = camera.view_projection(1.5) @ corners.T
        ndc = clip[:3] / clip[3]
        assert (np.abs(ndc[:2]) <= 1.0).all(), name  # every corner on screen
        offset = np.subtract(camera.eye, camera.target)
        np.testing.assert_allclose(offset / np.linalg.norm(offset), direction, atol=1e-9)
    camera = standard_view("front", bounds)
    turned = camera.turned(1.0)
    before, after = np.subtract(camera.eye, camera.target), np.subtract(turned.eye, turned.target)
    assert np.linalg.norm(after) == pytest.approx(np.linalg.norm(before))
    angle = np.degrees(np.arccos(np.dot(before, after) / np.linalg.norm(before) ** 2))
    assert angle == pytest.approx(1.0) and turned.target == camera.target


VALID_DOCUMENT = {
    "asset": {"version": "2.0", "generator": "hand"},
    "meshes": [
        {"primitives": [{"attributes": {"POSITION": 0, "_CUSTOM": 1}, "targets": [{"POSITION": 1}]}], "weights": [0.5]}
    ],
    "accessors": [
        {"componentType": 5126, "count": 3, "type": "VEC3", "max": [1, 1, 1], "min": [0, 0, 0]},
        {"componentType": 5126, "count": 3, "type": "VEC3"},
    ],
    "nodes": [{"mesh": 0, "weights": [1], "children": []}],
    "scenes": [{"nodes": [0]}],
    "scene": 0,
    "animations": [
        {
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
            "samplers": [{"input": 0, "output": 1, "interpolation": "LINEAR"}],
        }
    ],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 1.5}}],
    "samplers": [{"magFilter": 9729, "wrapS": 10497}],
    "materials": [
        {
            "extras": {"anything": [1, "two", None]},
            "pbrMetallicRoughness": {
                "baseColorFactor": [1, 1, 1, 1],
                "baseColorTexture": {
                    "index": 0,
                    "texCoord": 0,
                    "extensions": {"KHR_texture_transform": {"scale": [2, 2]}},
                },
            },
            "extensions": {"KHR_materials_unlit": {}},
            "alphaCutoff": 0.5,
            "emissiveFactor": [0, 0, 0],
        }
    ],
}


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (lambda d: None, None),  # morph targets, animations, cameras, samplers, extensions: all fine
        (lambda d: d["meshes"].append(None), "not a valid glTF file"),  # pygltflib itself fails on these
        (lambda d: d["accessors"][0].update(count="three"), "not a valid glTF file"),
        (lambda d: d["accessors"][0].update(count=-3), "accessors[0].count must be a non-negative integer"),
        (lambda d: d["accessors"].append(None), "accessors[2] must not be null"),
        (lambda d: d["accessors"][0].update(bufferView=-1), "accessors[0].bufferView must be a non-negative"),
        (lambda d: d["meshes"][0]["primitives"][0].update(attributes=5), "not a valid glTF file"),
        (lambda d: d["meshes"][0]["primitives"][0]["targets"][0].update(NORMAL="x"), "targets[0].NORMAL must be"),
        (lambda d: d["nodes"][0].update(children=[0, None]), "not a valid glTF file"),
        (lambda d: d["scenes"][0].update(nodes=[0, -1]), "scenes[0].nodes[1] must be a non-negative integer"),
        (
            lambda d: d["materials"][0].update(alphaCutoff=float("nan")),
            "not a valid glTF file (NaN is not a JSON number)",
        ),
        (lambda d: d["cameras"][0].update(perspective=[0.7]), "not a valid glTF file"),
    ],
)
def test_the_glTF_JSON_types_are_checked_before_reading(change, problem):
    """Wrong JSON types never reach a reader: pygltflib refuses some while building its objects,
    the type check (extrutool.gltf.schema) the rest, each as one InputError."""
    from pathlib import Path

    from extrutool.gltf.reader import parse_gltf_bytes

    document = copy.deepcopy(VALID_DOCUMENT)
    change(document)
    data = json.dumps(document).encode()
    if problem is None:
        parse_gltf_bytes(data, Path("asset.gltf"))
    else:
        with pytest.raises(InputError, match=re.escape(problem)):
            parse_gltf_bytes(data, Path("asset.gltf"))
