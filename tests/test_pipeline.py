"""The asset pipeline on assets that look like real ones: unwrap, apply with targets and UV
sets, the fallback for plain viewers, validation, and nothing of the input lost."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh

import extrutool
from extrutool.commands.main import main
from extrutool.core.frames import vertex_tangents
from extrutool.demo import builtin
from extrutool.gltf.document import load_document
from extrutool.gltf.extras import EXTRAS_KEY
from extrutool.unwrap.options import UnwrapOptions
from extrutool.unwrap.unwrap import unwrap_document

from . import procedural
from .conftest import assert_valid_gltf, deliberately_invalid


@pytest.fixture(scope="module")
def emap():
    return extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 128, 128))


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("procedural")
    return {name: build(folder / f"{name}.glb") for name, build in procedural.BUILDERS.items()}


def _json(path: Path) -> dict:
    return json.loads(pygltflib.GLTF2().load(str(path)).to_json())


def _accessor_values(path: Path, index: int) -> np.ndarray:
    document = load_document(path)
    return document.read(index)


@pytest.mark.parametrize("name", list(procedural.BUILDERS))
def test_unwrap_then_apply_keeps_the_geometry_and_validates(gl, tmp_path, assets, emap, gltf_validator, name):
    source = assets[name]
    unwrapped = tmp_path / f"{name}-uv.glb"
    assert main(["unwrap", str(source), "-o", str(unwrapped)]) == 0
    assert_valid_gltf(gltf_validator(unwrapped))
    np.testing.assert_allclose(procedural.world_triangles(unwrapped), procedural.world_triangles(source), atol=1e-5)

    document = load_document(unwrapped)
    before = load_document(source)
    for mesh, old_mesh in zip(document.gltf.meshes, before.gltf.meshes, strict=True):
        for primitive, old in zip(mesh.primitives, old_mesh.primitives, strict=True):
            had_uvs = old.attributes.TEXCOORD_0 is not None
            atlas = primitive.attributes.TEXCOORD_1 if had_uvs else primitive.attributes.TEXCOORD_0
            uvs = document.read(atlas)
            assert np.isfinite(uvs).all() and uvs.min() >= 0.0 and uvs.max() <= 1.0
            if had_uvs:  # the input's own UVs are kept, vertex for vertex
                positions = document.read(primitive.attributes.POSITION)
                old_positions = before.read(old.attributes.POSITION)
                old_uvs = before.read(old.attributes.TEXCOORD_0)
                kept = document.read(primitive.attributes.TEXCOORD_0)
                for vertex in range(0, len(positions), max(1, len(positions) // 50)):
                    matches = np.nonzero(np.all(np.abs(old_positions - positions[vertex]) < 1e-6, axis=1))[0]
                    assert any(np.allclose(old_uvs[m], kept[vertex]) for m in matches)

    uv_set = 1 if before.gltf.meshes[0].primitives[0].attributes.TEXCOORD_0 is not None else 0
    asset = tmp_path / f"{name}.glb"
    argv = ["apply", str(unwrapped), "-m", str(tmp_path / "map.png"), "-o", str(asset), "--depth", "0.03"]
    extrutool.save_map(emap, tmp_path / "map.png")
    assert main([*argv, "--uv-set", str(uv_set)]) == 0
    assert_valid_gltf(gltf_validator(asset))
    np.testing.assert_allclose(procedural.world_triangles(asset), procedural.world_triangles(source), atol=1e-5)
    scene = extrutool.load_scene(asset)
    assert all(p.extrusion is not None and p.extrusion.tex_coord == uv_set for p in scene.primitives)
    image = extrutool.preview(asset, size=(96, 96))
    assert image[..., 3].any()


def test_apply_keeps_everything_it_does_not_change(tmp_path, assets, emap, gltf_validator):
    source = assets["rich"]
    output = tmp_path / "rich-extruded.glb"
    extrutool.save_asset(extrutool.apply(source, emap, depth=0.02, materials=["panel"], tiles=(2, 2)), output)
    assert_valid_gltf(gltf_validator(output))
    before, after = _json(source), _json(output)
    assert after["nodes"] == before["nodes"] and after["scenes"] == before["scenes"]
    assert after["animations"] == before["animations"]
    assert after["materials"][0] == before["materials"][0]  # "painted" was not targeted
    panel = after["materials"][1]
    assert panel["extras"]["game"] == {"surface": "wood"} and panel["extras"][EXTRAS_KEY]["tiles"] == [2.0, 2.0]
    assert panel["pbrMetallicRoughness"]["baseColorFactor"] == [0.2, 0.5, 0.9, 1.0]
    assert panel["alphaMode"] == "MASK"
    for slot in (panel["pbrMetallicRoughness"]["baseColorTexture"], panel["normalTexture"]):
        assert slot["extensions"]["KHR_texture_transform"] == {"scale": [2.0, 2.0]}
    # Accessor data of the animation and of the untouched primitive are byte for byte the same.
    for index in (before["animations"][0]["samplers"][0]["input"], before["animations"][0]["samplers"][0]["output"]):
        np.testing.assert_array_equal(_accessor_values(output, index), _accessor_values(source, index))
    first_before, first_after = before["meshes"][0]["primitives"][0], after["meshes"][0]["primitives"][0]
    assert first_after == first_before  # no TANGENT added where no normal map is used
    colors = _accessor_values(output, first_after["attributes"]["COLOR_0"])
    np.testing.assert_array_equal(colors, _accessor_values(source, first_before["attributes"]["COLOR_0"]))
    second = after["meshes"][0]["primitives"][1]["attributes"]
    assert "TANGENT" in second and "NORMAL" in second
    # The preview extrudes exactly the targeted primitive, with the node transforms applied.
    scene = extrutool.load_scene(output)
    assert [p.extrusion is not None for p in scene.primitives] == [False, True]
    trimesh_scene = trimesh.load(str(output), force="scene", process=False)
    assert len(trimesh_scene.geometry) == 2


def test_apply_to_an_unknown_material_names_the_ones_there(tmp_path, assets, emap, capfd):
    extrutool.save_map(emap, tmp_path / "map.png")
    argv = ["apply", str(assets["rich"]), "-m", str(tmp_path / "map.png"), "-o", str(tmp_path / "x.glb")]
    assert main([*argv, "--depth", "0.1", "--material", "steel"]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no material named 'steel'" in err[0] and "'painted'" in err[0] and "'panel'" in err[0]
    assert not (tmp_path / "x.glb").exists()


def test_a_chosen_uv_set_is_the_one_rendered(gl, tmp_path, emap):
    quad = builtin.quad()
    good = extrutool.preview(extrutool.apply(quad, emap, depth=0.05), size=(128, 128))
    from extrutool.extrude.apply import document_from_meshes

    document = document_from_meshes([quad])
    primitive = document.gltf.meshes[0].primitives[0]
    primitive.attributes.TEXCOORD_1 = primitive.attributes.TEXCOORD_0
    primitive.attributes.TEXCOORD_0 = document.add_accessor(np.full((4, 2), 0.5, np.float32))  # degenerate
    path = tmp_path / "two-sets.glb"
    document.save(path)
    chosen = extrutool.preview(extrutool.apply(path, emap, depth=0.05, uv_set=1), size=(128, 128))
    np.testing.assert_array_equal(chosen, good)
    with pytest.raises(extrutool.InputError, match="has no TEXCOORD_3"):
        extrutool.apply(path, emap, depth=0.05, uv_set=3)


def test_unwrap_splits_every_attribute_and_can_replace_the_uvs(tmp_path, assets):
    document = load_document(assets["rich"])
    old = load_document(assets["rich"])
    done = unwrap_document(document, UnwrapOptions(replace=True))
    assert {p.uv_set for p in done} == {"TEXCOORD_0"}
    for primitive, original in zip(document.gltf.meshes[0].primitives, old.gltf.meshes[0].primitives, strict=True):
        assert primitive.attributes.TEXCOORD_1 is None  # replaced, not added
        positions = document.read(primitive.attributes.POSITION)
        old_positions = old.read(original.attributes.POSITION)
        if original.attributes.COLOR_0 is not None:
            colors, old_colors = document.read(primitive.attributes.COLOR_0), old.read(original.attributes.COLOR_0)
            for vertex, position in enumerate(positions):
                source = np.nonzero(np.all(np.abs(old_positions - position) < 1e-7, axis=1))[0]
                assert (old_colors[source] == colors[vertex]).all(axis=1).any()
    assert document.gltf.animations and len(document.gltf.nodes) == len(old.gltf.nodes)


def test_unwrap_guard_stops_a_run_past_its_limit_and_survives_a_crash(tmp_path, assets, monkeypatch, capfd):
    output = tmp_path / "never.glb"
    status = main(["unwrap", str(assets["icosphere"]), "-o", str(output), "--time-limit", "0.01"])
    err = capfd.readouterr().err.strip().splitlines()
    assert status == 1 and len(err) == 1 and "xatlas did not finish within 0.01 s" in err[0]
    assert not output.exists()
    crash = tmp_path / "crash.py"
    crash.write_text("import os, signal\nos.kill(os.getpid(), signal.SIGSEGV)\n")
    monkeypatch.setattr("extrutool.unwrap.unwrap._WORKER", crash)
    assert main(["unwrap", str(assets["cylinder"]), "-o", str(output)]) == 1
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "xatlas failed (signal 11)" in err[0] and not output.exists()


def test_degenerate_and_nan_meshes(tmp_path, capfd):
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 2, 0]], float)
    faces = np.array([[0, 1, 2], [1, 3, 2], [0, 0, 1], [0, 1, 1]])  # two good, two degenerate
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    degenerate = tmp_path / "degenerate.ply"
    mesh.export(degenerate)
    output = tmp_path / "out.glb"
    assert main(["unwrap", str(degenerate), "-o", str(output)]) == 0
    err = capfd.readouterr().err
    assert "warning" in err and "dropped 2 degenerate triangle(s)" in err
    assert len(trimesh.load(str(output), force="mesh").faces) == 2
    flat = tmp_path / "flat.stl"
    trimesh.Trimesh([[0, 0, 0], [1, 1, 1], [2, 2, 2]], [[0, 1, 2]], process=False).export(flat)  # collinear
    assert main(["unwrap", str(flat), "-o", str(output)]) == 1
    assert "only degenerate" in capfd.readouterr().err
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    assert main(["unwrap", str(nan), "-o", str(output)]) == 1
    assert "NaN or infinite" in capfd.readouterr().err


def test_ply_and_stl_without_uvs_are_unwrapped_on_request(gl, tmp_path, emap, gltf_validator, capfd):
    extrutool.save_map(emap, tmp_path / "map.png")
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    box.visual = trimesh.visual.ColorVisuals(box, vertex_colors=np.tile([200, 100, 50, 255], (8, 1)))
    for suffix in (".ply", ".stl"):
        source = tmp_path / f"box{suffix}"
        box.export(source)
        output = tmp_path / f"box-{suffix[1:]}.glb"
        argv = ["apply", str(source), "-m", str(tmp_path / "map.png"), "-o", str(output), "--depth", "0.05"]
        assert main(argv) == 1 and "unwrap it first" in capfd.readouterr().err
        assert main([*argv, "--unwrap"]) == 0
        assert_valid_gltf(gltf_validator(output))
        attributes = pygltflib.GLTF2().load(str(output)).meshes[0].primitives[0].attributes
        assert attributes.TEXCOORD_0 is not None and attributes.TANGENT is not None
        if suffix == ".ply":
            assert attributes.COLOR_0 is not None  # the file's vertex colours come along
        assert extrutool.preview(output, size=(64, 64))[..., 3].any()


def test_fallback_normal_map_and_tangents_follow_gltf_conventions(tmp_path, assets, emap):
    from extrutool.gltf.fallback import normal_map

    mask = np.zeros((32, 32), bool)
    mask[8:24, 8:24] = True
    normals = normal_map(extrutool.bake(mask)).astype(int) - 128
    assert normals[16, 9, 0] < -40 and abs(normals[16, 9, 1]) <= 1  # left rim leans to -u
    assert normals[9, 16, 1] > 40  # top rim (small v) leans up the image: +Y
    assert (normals[16, 16] == [0, 0, 127]).all() and (normals[0, 0] == [0, 0, 127]).all()
    # Tangents: unit, orthogonal to the normal, along +u; w flips with mirrored UVs.
    quad = builtin.quad()
    tangents = vertex_tangents(quad.positions, quad.normals, quad.uvs, quad.indices)
    mirrored_uvs = quad.uvs * [-1.0, 1.0] + [1.0, 0.0]
    mirrored = vertex_tangents(quad.positions, quad.normals, mirrored_uvs, quad.indices)
    np.testing.assert_allclose(np.linalg.norm(tangents[:, :3], axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.sum(tangents[:, :3] * quad.normals, axis=1), 0.0, atol=1e-6)
    assert (tangents[:, 3] == 1.0).all() and (mirrored[:, 3] == -1.0).all()
    np.testing.assert_allclose(tangents[:, :3], -mirrored[:, :3], atol=1e-6)


def test_validate_command(tmp_path, assets, emap, capfd):
    good = tmp_path / "good.glb"
    extrutool.save_asset(extrutool.apply(assets["split-box"], emap, depth=0.05), good)
    assert main(["validate", str(good)]) == 0
    out = capfd.readouterr().out
    assert "0 errors, 0 warnings" in out and "extrutool schema ok, 1 extruded primitive(s)" in out
    gltf = pygltflib.GLTF2().load(str(good))
    gltf.materials[0].extras[EXTRAS_KEY]["depth"] = -1.0
    broken = deliberately_invalid(tmp_path / "broken.glb")
    gltf.save(str(broken))
    assert main(["validate", str(broken), "--json"]) == 1
    report = json.loads(capfd.readouterr().out)
    assert report["ok"] is False and "depth" in report["schema_problem"]
    gltf = pygltflib.GLTF2().load(str(good))
    gltf.accessors[0].count = 10**6  # runs past its bufferView: a Khronos error
    invalid = deliberately_invalid(tmp_path / "invalid.glb")
    gltf.save(str(invalid))
    assert main(["validate", str(invalid)]) == 1
    summary = capfd.readouterr().out.strip().splitlines()[-1]
    assert int(summary.split(": ")[1].split(" errors")[0]) > 0, summary


def test_output_size_stays_close_to_the_input(tmp_path, assets, emap):
    """glb size at most 1.2x the input plus the embedded maps; the fallback normal map also needs
    TANGENT (16 bytes a vertex), which is counted with it."""
    source = assets["icosphere"]
    for normal_map in (False, True):
        output = tmp_path / f"ico-{normal_map}.glb"
        extrutool.save_asset(extrutool.apply(source, emap, depth=0.05, normal_map=normal_map), output)
        gltf = pygltflib.GLTF2().load(str(output))
        maps = sum(gltf.bufferViews[image.bufferView].byteLength for image in gltf.images)
        vertices = gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].count
        tangents = 16 * vertices if normal_map else 0
        assert (gltf.meshes[0].primitives[0].attributes.TANGENT is not None) == normal_map
        assert os.path.getsize(output) <= 1.2 * os.path.getsize(source) + maps + tangents


def test_gltf_with_external_buffer_and_image_comes_out_self_contained(gl, tmp_path, assets, emap):
    """A .gltf with its buffer and texture in files beside it: read, extruded, written as one
    .glb with the same geometry and the texture's bytes embedded unchanged."""
    gltf = pygltflib.GLTF2().load(str(assets["rich"]))
    blob = gltf.binary_blob()
    image = gltf.images[0]
    view = gltf.bufferViews[image.bufferView]
    png = blob[view.byteOffset : view.byteOffset + view.byteLength]
    folder = tmp_path / "external"
    folder.mkdir()
    (folder / "red texture.png").write_bytes(png)
    image.bufferView, image.uri = None, "red%20texture.png"
    (folder / "geometry.bin").write_bytes(blob)
    gltf.buffers[0].uri = "geometry.bin"
    gltf._glb_data = None
    source = folder / "rich.gltf"
    source.write_text(gltf.to_json())
    output = tmp_path / "from-gltf.glb"
    extrutool.save_asset(extrutool.apply(source, emap, depth=0.05, materials=["panel"]), output)
    np.testing.assert_allclose(procedural.world_triangles(output), procedural.world_triangles(assets["rich"]))
    written = pygltflib.GLTF2().load(str(output))
    assert all(buffer.uri is None for buffer in written.buffers) and all(i.uri is None for i in written.images)
    data = written.binary_blob()
    first = written.bufferViews[written.images[0].bufferView]
    assert data[first.byteOffset : first.byteOffset + first.byteLength] == png
    escaping = folder / "escape.gltf"
    gltf.buffers[0].uri = "../outside.bin"
    escaping.write_text(gltf.to_json())
    with pytest.raises(extrutool.InputError, match="outside the asset's folder"):
        extrutool.apply(escaping, emap, depth=0.05)


def test_non_manifold_mesh_unwraps(tmp_path):
    """Three triangles on one edge (a fin) and a bow tie (two triangles sharing one vertex)."""
    vertices = np.array(
        [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1], [2, 0, 0], [2, 1, 0], [3, 0, 0]], float
    )
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 5, 6], [5, 7, 6]])
    source = tmp_path / "fin.ply"
    trimesh.Trimesh(vertices, faces, process=False).export(source)
    output = tmp_path / "fin.glb"
    assert main(["unwrap", str(source), "-o", str(output)]) == 0
    np.testing.assert_allclose(procedural.world_triangles(output), procedural.world_triangles_of(vertices, faces))


def _quantized_sparse_quad(path: Path) -> Path:
    """A quad as gltfpack and Blender write them: KHR_mesh_quantization (int16 positions under a
    scaling node, int8 normals, uint16 texture coordinates) and UVs in a sparse accessor."""
    from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
    from extrutool.gltf.document import empty_document

    document = empty_document(path)
    gltf = document.gltf
    positions = np.array([[-500, -500, 0], [500, -500, 0], [500, 500, 0], [-500, 500, 0]], np.int16)
    normals = np.tile(np.array([0, 0, 127], np.int8), (4, 1))
    uvs = np.array([[0, 65535], [65535, 65535], [65535, 0], [0, 0]], np.uint16)
    attributes = pygltflib.Attributes(
        POSITION=document.add_accessor(positions, bounds=True),
        NORMAL=document.add_accessor(normals, normalized=True),
    )
    gltf.accessors.append(
        pygltflib.Accessor(
            byteOffset=None,
            componentType=5123,
            normalized=True,
            count=4,
            type="VEC2",
            sparse=pygltflib.Sparse(
                count=4,
                indices=pygltflib.AccessorSparseIndices(
                    bufferView=document.add_view(np.arange(4, dtype=np.uint8).tobytes()), componentType=5121
                ),
                values=pygltflib.AccessorSparseValues(bufferView=document.add_view(uvs.tobytes())),
            ),
        )
    )
    attributes.TEXCOORD_0 = len(gltf.accessors) - 1
    indices = document.add_accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16), target=ELEMENT_ARRAY_BUFFER)
    gltf.meshes.append(pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=attributes, indices=indices)]))
    gltf.nodes.append(pygltflib.Node(mesh=0, scale=[0.001, 0.001, 0.001]))
    gltf.scenes[0].nodes.append(0)
    document.use_extension("KHR_mesh_quantization", required=True)
    document.save(path)
    return path


def test_quantized_and_sparse_inputs(gl, tmp_path, emap, gltf_validator):
    source = _quantized_sparse_quad(tmp_path / "quantized.glb")
    assert_valid_gltf(gltf_validator(source))  # the input itself is a valid asset
    plain = extrutool.preview(extrutool.apply(builtin.quad(), emap, depth=0.05), size=(96, 96))
    quantized = extrutool.preview(extrutool.apply(source, emap, depth=0.05), size=(96, 96))
    assert np.mean(plain[..., 3] != quantized[..., 3]) < 0.01  # 16-bit UVs and int16 positions: nearly exact
    unwrapped = tmp_path / "quantized-uv.glb"
    assert main(["unwrap", str(source), "-o", str(unwrapped)]) == 0
    (primitive,) = extrutool.load_scene(unwrapped).primitives
    np.testing.assert_allclose(np.sort(primitive.mesh.positions, axis=0)[[0, -1]], [[-0.5, -0.5, 0], [0.5, 0.5, 0]])


def _two_primitive_asset(path: Path) -> Path:
    """Two quads in one mesh: the first with a custom attribute, 3-byte colours and one UV set;
    the second with two UV sets and TANGENTs made for TEXCOORD_0."""
    from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
    from extrutool.gltf.document import empty_document

    document = empty_document(path)
    gltf = document.gltf
    quad = builtin.quad()
    faces = quad.indices.reshape(-1).astype(np.uint16)

    def base(offset: float) -> pygltflib.Attributes:
        return pygltflib.Attributes(
            POSITION=document.add_accessor(np.add(quad.positions, [offset, 0, 0]).astype(np.float32), bounds=True),
            NORMAL=document.add_accessor(quad.normals),
            TEXCOORD_0=document.add_accessor(quad.uvs),
        )

    first = base(-0.6)
    first.COLOR_0 = document.add_accessor(
        np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]], np.uint8), normalized=True
    )
    first._BATCHID = document.add_accessor(np.arange(4, dtype=np.float32))
    second = base(0.6)
    second.TEXCOORD_1 = document.add_accessor(quad.uvs[:, ::-1].copy())  # u and v swapped: another frame
    second.TANGENT = document.add_accessor(vertex_tangents(quad.positions, quad.normals, quad.uvs, quad.indices))
    primitives = [
        pygltflib.Primitive(attributes=attributes, indices=document.add_accessor(faces, target=ELEMENT_ARRAY_BUFFER))
        for attributes in (first, second)
    ]
    gltf.meshes.append(pygltflib.Mesh(name="pair", primitives=primitives))
    gltf.nodes.append(pygltflib.Node(mesh=0))
    gltf.scenes[0].nodes.append(0)
    document.save(path)
    return path


def test_unwrap_splits_custom_and_small_attributes_and_numbers_uv_sets_without_gaps(tmp_path):
    source = _two_primitive_asset(tmp_path / "pair.glb")
    output = tmp_path / "pair-uv.glb"
    assert main(["unwrap", str(source), "-o", str(output)]) == 0  # validated after the test: alignment, counts
    document, old = load_document(output), load_document(source)
    first, second = document.gltf.meshes[0].primitives
    assert first.attributes.TEXCOORD_1 is not None and getattr(second.attributes, "TEXCOORD_2", None) is not None
    positions = document.read(first.attributes.POSITION)
    batch = document.read(first.attributes._BATCHID)[:, 0]
    colors = document.read(first.attributes.COLOR_0)
    old_first = old.gltf.meshes[0].primitives[0]
    old_positions, old_batch = old.read(old_first.attributes.POSITION), old.read(old_first.attributes._BATCHID)[:, 0]
    old_colors = old.read(old_first.attributes.COLOR_0)
    for vertex, position in enumerate(positions):
        source_vertex = int(np.argmin(np.linalg.norm(old_positions - position, axis=1)))
        assert batch[vertex] == old_batch[source_vertex]
        np.testing.assert_array_equal(colors[vertex], old_colors[source_vertex])
    replaced = tmp_path / "pair-replaced.glb"
    assert main(["unwrap", str(source), "-o", str(replaced), "--replace-uvs"]) == 0
    # The replaced sets' data is gone, not left behind unused.
    accessors = pygltflib.GLTF2().load(str(replaced)).accessors
    assert len(accessors) == len(pygltflib.GLTF2().load(str(source)).accessors)


def test_tangents_follow_the_uv_set_the_normal_map_reads(tmp_path, emap):
    source = _two_primitive_asset(tmp_path / "pair.glb")
    output = tmp_path / "pair-set1.glb"
    document = load_document(source)
    document.gltf.meshes[0].primitives = document.gltf.meshes[0].primitives[1:]  # the one with two sets
    document.save(source)
    extrutool.save_asset(extrutool.apply(source, emap, depth=0.05, uv_set=1), output)
    written = load_document(output)
    (primitive,) = written.gltf.meshes[0].primitives
    tangents = written.read(primitive.attributes.TANGENT)
    quad = builtin.quad()
    expected = vertex_tangents(quad.positions, quad.normals, quad.uvs[:, ::-1].copy(), quad.indices)
    np.testing.assert_allclose(tangents, expected, atol=1e-6)


def test_meshes_outside_every_scene_are_checked_and_rewritten(tmp_path):
    """glTF allows meshes no scene uses (a library file): apply and unwrap rewrite every mesh, so
    they check every mesh, not only the scene's."""
    quad = tmp_path / "quad.glb"
    extrutool.save_asset(
        extrutool.apply(builtin.quad(), extrutool.bake(builtin.shape_sheet_image(64)), depth=0.05), quad
    )
    gltf = pygltflib.GLTF2().load(str(quad))
    gltf.scenes, gltf.scene = [], None
    library = deliberately_invalid(tmp_path / "library.glb")  # no scene: the validator warns
    gltf.save_binary(str(library))
    argv = ["apply", str(library), "-m", str(tmp_path / "m.png"), "-o", str(tmp_path / "out.glb"), "--depth", "0.1"]
    extrutool.save_map(extrutool.bake(builtin.shape_sheet_image(64)), tmp_path / "m.png")
    assert main(argv) == 0
    deliberately_invalid(tmp_path / "out.glb")
    written = pygltflib.GLTF2().load(str(tmp_path / "out.glb"))
    assert written.materials[0].extras[EXTRAS_KEY]["depth"] == 0.1
    # The same library with a broken index accessor in its unused mesh is refused.
    gltf.meshes[0].primitives[0].indices = 999
    gltf.save_binary(str(library))
    assert main([*argv[:-4], "-o", str(tmp_path / "out2.glb"), "--depth", "0.1"]) == 1
    assert not (tmp_path / "out2.glb").exists()


def test_images_in_formats_extrutool_does_not_decode_are_carried_through(tmp_path):
    """apply checks the headers of the PNG and JPEG images it carries; a KTX2 image (through an
    extension, with a fallback) is passed on untouched rather than refused."""
    asset = tmp_path / "quad.glb"
    extrutool.save_asset(
        extrutool.apply(builtin.quad(), extrutool.bake(builtin.shape_sheet_image(64)), depth=0.05), asset
    )
    gltf = pygltflib.GLTF2().load(str(asset))
    blob = gltf.binary_blob()
    ktx2 = b"\xabKTX 20\xbb\r\n\x1a\n" + bytes(64)
    offset = len(blob) + (-len(blob) % 4)
    gltf.set_binary_blob(blob + bytes(offset - len(blob)) + ktx2)
    gltf.buffers[0].byteLength = offset + len(ktx2)
    gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=len(ktx2)))
    gltf.images.append(pygltflib.Image(bufferView=len(gltf.bufferViews) - 1, mimeType="image/ktx2"))
    gltf.save_binary(str(deliberately_invalid(asset)))  # an unused image: the validator says so
    extrutool.save_map(extrutool.bake(builtin.shape_sheet_image(64)), tmp_path / "m.png")
    out = deliberately_invalid(tmp_path / "out.glb")
    assert main(["apply", str(asset), "-m", str(tmp_path / "m.png"), "-o", str(out), "--depth", "0.1"]) == 0
    written = pygltflib.GLTF2().load(str(out))
    assert any(image.mimeType == "image/ktx2" for image in written.images)


def test_an_edited_or_replaced_asset_is_written_as_it_is_now(tmp_path, emap):
    """asset_to_glb and save_asset encode the asset as it is when called: a dataclasses.replace
    copy gets its own fields, and an edit to the document after apply is seen (an earlier cache of
    the encoded bytes, shared by the copy, served the first encoding to both)."""
    asset = extrutool.apply(builtin.quad(), emap, depth=0.05, base_color=(0.2, 0.5, 0.9, 1.0))
    first = pygltflib.GLTF2.load_from_bytes(extrutool.asset_to_glb(asset))
    assert extrutool.asset_to_glb(asset) is extrutool.asset_to_glb(asset)  # unchanged: encoded once
    assert first.materials[0].pbrMetallicRoughness.baseColorFactor == [0.2, 0.5, 0.9, 1.0]
    assert first.materials[0].extras[EXTRAS_KEY]["depth"] == 0.05

    replaced = dataclasses.replace(
        asset, base_color=(1.0, 0.0, 0.0, 1.0), material=dataclasses.replace(asset.material, depth=0.1)
    )
    written = pygltflib.GLTF2.load_from_bytes(extrutool.asset_to_glb(replaced))
    assert written.materials[0].pbrMetallicRoughness.baseColorFactor == [1.0, 0.0, 0.0, 1.0]
    assert written.materials[0].extras[EXTRAS_KEY]["depth"] == 0.1

    asset.document.gltf.nodes[0].translation = [0.0, 0.0, 2.0]
    extrutool.save_asset(asset, tmp_path / "edited.glb")
    edited = pygltflib.GLTF2().load(str(tmp_path / "edited.glb"))
    assert edited.nodes[0].translation == [0.0, 0.0, 2.0]
    assert edited.materials[0].pbrMetallicRoughness.baseColorFactor == [0.2, 0.5, 0.9, 1.0]  # the original's own
    assert pygltflib.GLTF2.load_from_bytes(extrutool.asset_to_glb(asset)).nodes[0].translation == [0.0, 0.0, 2.0]


def test_obj_and_mtl_in_latin_1_load_with_or_without_charset_normalizer(tmp_path, monkeypatch):
    """OBJ and MTL files from older tools are often latin-1. extrutool decodes them itself
    (UTF-8, else latin-1, which every byte is and OBJ's ASCII keywords survive): trimesh would try
    UTF-8 and then import charset_normalizer, which nothing declares, so in a fresh environment
    such a file was "not a readable obj mesh (No module named 'charset_normalizer')"."""
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)  # its import fails, as where it is missing
    quad = (Path(__file__).parent / "corpus" / "good" / "quad.obj").read_bytes()
    body = quad.split(b"o quad\n", 1)[1]  # vertices, UVs, normals and two triangles, in ASCII
    (tmp_path / "old.mtl").write_bytes(b"# \xe9t\xe9 2004\nnewmtl caf\xe9\nKd 0.8 0.4 0.2\n")
    obj = tmp_path / "old.obj"
    obj.write_bytes(b"# r\xe9sum\xe9\nmtllib old.mtl\no caf\xe9\nusemtl caf\xe9\n" + body)
    with pytest.raises(UnicodeDecodeError):
        obj.read_bytes().decode("utf-8")

    document = load_document(obj)
    assert [node.name for node in document.gltf.nodes] == ["café"]
    (material,) = document.gltf.materials
    assert material.name == "café"  # the MTL, decoded the same way, gave its colour
    assert material.pbrMetallicRoughness.baseColorFactor == pytest.approx([0.8, 0.4, 0.2, 1.0], abs=1e-2)
    (primitive,) = document.gltf.meshes[0].primitives
    assert len(document.read(primitive.indices).reshape(-1)) == 6
    (mesh,) = extrutool.load_mesh(obj)
    assert mesh.name == "café" and len(mesh.indices) == 2


def test_apply_unwraps_on_request_with_true_or_options(tmp_path, emap):
    """``apply(..., unwrap=True)`` is ``unwrap=UnwrapOptions()``: the atlas becomes TEXCOORD_1 and
    the map uses it; anything else is a usage error, not a traceback."""
    path = procedural.split_box(tmp_path / "box.glb")
    for unwrap in (True, UnwrapOptions(resolution=256)):
        asset = extrutool.apply(path, emap, depth=0.01, unwrap=unwrap)
        assert asset.material.tex_coord == 1
        attributes = asset.document.gltf.meshes[0].primitives[0].attributes
        assert attributes.TEXCOORD_1 is not None
    with pytest.raises(extrutool.UsageError, match="unwrap must be"):
        extrutool.apply(path, emap, depth=0.01, unwrap="yes")
