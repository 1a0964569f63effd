"""glTF materials and the vertex data they read, as load_scene gives them to the renderer:
factors, texture slots (UV set, KHR_texture_transform, sampler), alpha, the unlit and emissive
strength extensions, the decoded textures, TEXCOORD_n, COLOR_0 and TANGENT (moved by node
transforms), and one clear error for each kind of bad input.

Every asset is written here with pygltflib; the expected values are the numbers written into
it (or the KHR_texture_transform README's own example), never what the reader returned."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pygltflib
import pytest

import extrutool
from extrutool.core.errors import ExtrutoolWarning, InputError
from extrutool.demo import builtin
from extrutool.gltf.constants import (
    CLAMP_TO_EDGE,
    ELEMENT_ARRAY_BUFFER,
    LINEAR,
    LINEAR_MIPMAP_NEAREST,
    MATERIALS_EMISSIVE_STRENGTH,
    MATERIALS_UNLIT,
    MIRRORED_REPEAT,
    NEAREST,
    REPEAT,
    TEXTURE_TRANSFORM,
)
from extrutool.gltf.document import Document, empty_document
from extrutool.gltf.materials import IDENTITY_UV_TRANSFORM, SurfaceMaterial, TextureRef
from extrutool.gltf.scene import load_scene

from .conftest import deliberately_invalid

# A unit quad in z = 0 facing +Z; u runs along +x and v (glTF: down the image) along -y.
QUAD_POSITIONS = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]], np.float32)
QUAD_UVS = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]], np.float32)
QUAD_FACES = np.array([[0, 1, 2], [0, 2, 3]])
# dP/du = +x, dP/dv = -y, N = +z: w cross(N, T) = w (+y) must be -y, so w = -1.
QUAD_TANGENTS = np.tile(np.array([1.0, 0.0, 0.0, -1.0], np.float32), (4, 1))


def _quad(document: Document, *, uv_sets: int = 1, material: int | None = None, **attributes) -> pygltflib.Primitive:
    """The quad as a primitive with ``uv_sets`` UV sets (set n is the quad's UVs + n / 8) and
    any further attributes given as arrays (COLOR_0=..., TANGENT=...)."""
    fields = pygltflib.Attributes(
        POSITION=document.add_accessor(QUAD_POSITIONS, bounds=True),
        NORMAL=document.add_accessor(np.tile(np.array([0.0, 0.0, 1.0], np.float32), (4, 1))),
    )
    for n in range(uv_sets):
        setattr(fields, f"TEXCOORD_{n}", document.add_accessor(QUAD_UVS + np.float32(n / 8)))
    for semantic, values in attributes.items():
        normalized = values.dtype != np.float32
        setattr(fields, semantic, document.add_accessor(values, normalized=normalized))
    indices = document.add_accessor(QUAD_FACES.reshape(-1).astype(np.uint16), target=ELEMENT_ARRAY_BUFFER)
    return pygltflib.Primitive(attributes=fields, indices=indices, material=material)


def _add_node(document: Document, primitives: list[pygltflib.Primitive], name: str = "quad", **node) -> int:
    gltf = document.gltf
    gltf.meshes.append(pygltflib.Mesh(name=name, primitives=primitives))
    gltf.nodes.append(pygltflib.Node(mesh=len(gltf.meshes) - 1, name=name, **node))
    gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)
    return len(gltf.nodes) - 1


def _texture(document: Document, pixels: np.ndarray, sampler: int | None = None) -> int:
    image = document.add_png(pixels, f"image {len(document.gltf.images)}")
    document.gltf.textures.append(pygltflib.Texture(source=image, sampler=sampler))
    return len(document.gltf.textures) - 1


def _pixels(channels: int, dtype=np.uint8) -> np.ndarray:
    """A 4 x 2 image whose every texel and channel differs."""
    top = np.iinfo(dtype).max
    values = np.arange(4 * 2 * channels).reshape(2, 4, channels) * (top // (8 * channels))
    return values.astype(dtype)


def _one_quad(path, material: pygltflib.Material | None = None, *, uv_sets: int = 1, **attributes) -> Document:
    """A document with the quad, drawn with ``material`` (None: no material)."""
    document = empty_document(path)
    if material is not None:
        document.gltf.materials.append(material)
    _add_node(document, [_quad(document, uv_sets=uv_sets, material=0 if material else None, **attributes)])
    return document


def _saved(document: Document, *, invalid: bool = False):
    path = document.save(document.origin)
    return deliberately_invalid(path) if invalid else path


# --- the material's fields -------------------------------------------------------------------


def test_every_material_field_is_read(tmp_path):
    document = empty_document(tmp_path / "full.glb")
    gltf = document.gltf
    gltf.samplers += [
        pygltflib.Sampler(
            wrapS=CLAMP_TO_EDGE, wrapT=MIRRORED_REPEAT, magFilter=NEAREST, minFilter=LINEAR_MIPMAP_NEAREST
        ),
        pygltflib.Sampler(),  # no filters named, default wrap
    ]
    base = _texture(document, _pixels(4), sampler=0)
    metal = _texture(document, _pixels(3), sampler=1)
    normal = _texture(document, _pixels(3))  # no sampler
    occlusion = _texture(document, _pixels(1), sampler=1)
    emissive = _texture(document, _pixels(3), sampler=0)
    for name in (TEXTURE_TRANSFORM, MATERIALS_EMISSIVE_STRENGTH):
        document.use_extension(name)
    gltf.materials.append(
        pygltflib.Material(
            name="everything",
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
                baseColorFactor=[0.9, 0.5, 0.25, 0.75],
                metallicFactor=0.3,
                roughnessFactor=0.6,
                baseColorTexture=pygltflib.TextureInfo(index=base, texCoord=1),
                metallicRoughnessTexture=pygltflib.TextureInfo(
                    index=metal,
                    extensions={TEXTURE_TRANSFORM: {"offset": [0.25, 0.5], "scale": [2.0, 3.0], "texCoord": 1}},
                ),
            ),
            normalTexture=pygltflib.NormalMaterialTexture(index=normal, scale=0.7),
            occlusionTexture=pygltflib.OcclusionTextureInfo(index=occlusion, strength=0.4, texCoord=1),
            emissiveTexture=pygltflib.TextureInfo(index=emissive),
            emissiveFactor=[1.0, 0.5, 0.0],
            extensions={MATERIALS_EMISSIVE_STRENGTH: {"emissiveStrength": 4.5}},
            alphaMode="MASK",
            alphaCutoff=0.35,
            doubleSided=True,
        )
    )
    _add_node(document, [_quad(document, uv_sets=2, material=0, TANGENT=QUAD_TANGENTS)])
    scene = load_scene(_saved(document))
    (primitive,) = scene.primitives
    clamp_mirror, nearest_mipmap = (CLAMP_TO_EDGE, MIRRORED_REPEAT), (NEAREST, LINEAR_MIPMAP_NEAREST)
    repeat, unnamed = (REPEAT, REPEAT), (None, None)
    assert primitive.material == SurfaceMaterial(
        name="everything",
        base_color=(0.9, 0.5, 0.25, 0.75),
        metallic=0.3,
        roughness=0.6,
        emissive=(1.0, 0.5, 0.0),
        emissive_strength=4.5,
        normal_scale=0.7,
        occlusion_strength=0.4,
        alpha_mode="MASK",
        alpha_cutoff=0.35,
        double_sided=True,
        unlit=False,
        base_color_texture=TextureRef(base, 1, IDENTITY_UV_TRANSFORM, clamp_mirror, nearest_mipmap),
        # The transform's texCoord overrides the textureInfo's 0.
        metallic_roughness_texture=TextureRef(metal, 1, (2.0, 0.0, 0.25, 0.0, 3.0, 0.5), repeat, unnamed),
        normal_texture=TextureRef(normal, 0, IDENTITY_UV_TRANSFORM, repeat, unnamed),
        occlusion_texture=TextureRef(occlusion, 1, IDENTITY_UV_TRANSFORM, repeat, unnamed),
        emissive_texture=TextureRef(emissive, 0, IDENTITY_UV_TRANSFORM, clamp_mirror, nearest_mipmap),
    )
    # The current renderer's view of it.
    assert primitive.base_color == (0.9, 0.5, 0.25, 0.75) and primitive.double_sided
    assert primitive.material.uv_sets_used() == 2
    assert sorted(scene.textures) == [base, metal, normal, occlusion, emissive]


def test_the_specification_defaults(tmp_path):
    """No material: glTF's default material (white, metallic 1, roughness 1), not the old grey.
    An empty material: the same numbers, from each field's own default."""
    for material in (None, pygltflib.Material()):
        scene = load_scene(_saved(_one_quad(tmp_path / f"{material is None}.glb", material)))
        got = scene.primitives[0].material
        assert got.base_color == (1.0, 1.0, 1.0, 1.0) and (got.metallic, got.roughness) == (1.0, 1.0)
        assert got.emissive == (0.0, 0.0, 0.0) and got.emissive_strength == 1.0
        assert (got.alpha_mode, got.alpha_cutoff, got.double_sided, got.unlit) == ("OPAQUE", 0.5, False, False)
        assert got.textures() == {} and dict(scene.textures) == {}


def test_unlit_and_blend(tmp_path):
    document = _one_quad(
        tmp_path / "unlit.glb",
        pygltflib.Material(
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorFactor=[0.2, 0.4, 0.6, 0.5]),
            extensions={MATERIALS_UNLIT: {}},
            alphaMode="BLEND",
        ),
    )
    document.use_extension(MATERIALS_UNLIT, required=True)  # a required unlit is supported
    material = load_scene(_saved(document)).primitives[0].material
    assert material.unlit and material.alpha_mode == "BLEND" and material.base_color == (0.2, 0.4, 0.6, 0.5)


# --- KHR_texture_transform -------------------------------------------------------------------


def _transformed_ref(tmp_path, transform: dict) -> TextureRef:
    document = empty_document(tmp_path / "transform.glb")
    texture = _texture(document, _pixels(4))
    document.use_extension(TEXTURE_TRANSFORM)
    info = pygltflib.TextureInfo(index=texture, extensions={TEXTURE_TRANSFORM: transform})
    document.gltf.materials.append(pygltflib.Material(emissiveTexture=info, emissiveFactor=[1.0, 1.0, 1.0]))
    _add_node(document, [_quad(document, material=0)])
    return load_scene(_saved(document)).primitives[0].material.emissive_texture


def _apply(transform: tuple[float, ...], uv: tuple[float, float]) -> tuple[float, float]:
    t = transform
    return (t[0] * uv[0] + t[1] * uv[1] + t[2], t[3] * uv[0] + t[4] * uv[1] + t[5])


def test_texture_transform_matches_the_readme_examples(tmp_path):
    """The KHR_texture_transform README: offset [0, 1], rotation 1.57079632679 and scale
    [0.5, 0.5] use "only the lower left quadrant of the source image, rotated clockwise 90
    degrees"; offset [0, 1] with scale [1, -1] "inverts the T axis"."""
    quadrant = _transformed_ref(tmp_path, {"offset": [0, 1], "rotation": 1.57079632679, "scale": [0.5, 0.5]})
    np.testing.assert_allclose(quadrant.transform, (0.0, 0.5, 0.0, -0.5, 0.0, 1.0), atol=1e-9)
    # The quad's corners land on the lower left quadrant (u in [0, 0.5], v in [0.5, 1], v down)
    # turned clockwise: the quadrant's top-left corner (0, 0.5) shows at the surface's top right.
    corners = {(0, 0): (0.0, 1.0), (1, 0): (0.0, 0.5), (1, 1): (0.5, 0.5), (0, 1): (0.5, 1.0)}
    for uv, expected in corners.items():
        np.testing.assert_allclose(_apply(quadrant.transform, uv), expected, atol=1e-9)
    flipped = _transformed_ref(tmp_path, {"offset": [0, 1], "scale": [1, -1]})
    for uv in ((0.0, 0.0), (0.25, 0.75), (1.0, 1.0)):
        np.testing.assert_allclose(_apply(flipped.transform, uv), (uv[0], 1.0 - uv[1]), atol=1e-12)


def test_texture_transform_scales_before_it_rotates(tmp_path):
    """T R S, not S R: with unequal scales the order shows. The numbers are CesiumGltf's test of
    KhrTextureTransform: offset (5, 12), rotation pi/2, scale (2, 0.5) take (1, 1) to (5.5, 10)."""
    ref = _transformed_ref(tmp_path, {"offset": [5, 12], "rotation": math.pi / 2, "scale": [2, 0.5]})
    np.testing.assert_allclose(_apply(ref.transform, (0.0, 0.0)), (5.0, 12.0), atol=1e-9)
    np.testing.assert_allclose(_apply(ref.transform, (1.0, 1.0)), (5.5, 10.0), atol=1e-9)
    assert ref.tex_coord == 0 and ref.wrap == (REPEAT, REPEAT)


# --- decoded textures ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("channels", "dtype"),
    [(1, np.uint8), (2, np.uint8), (3, np.uint8), (4, np.uint8), (4, np.uint16), (1, np.uint16)],
)
def test_textures_are_decoded_to_rgba(tmp_path, channels, dtype):
    document = empty_document(tmp_path / "texture.glb")
    written = _pixels(channels, dtype)
    texture = _texture(document, written)
    document.gltf.materials.append(_pbr(baseColorTexture=pygltflib.TextureInfo(index=texture)))
    _add_node(document, [_quad(document, material=0)])
    pixels = load_scene(_saved(document)).textures[texture]
    assert pixels.shape == (2, 4, 4)
    if dtype == np.uint8:
        assert pixels.dtype == np.uint8
        expected = written.astype(np.float64)
        opaque = 255.0
    else:  # 16-bit images come as floats in [0, 1]
        assert pixels.dtype == np.float32
        expected = written / 65535.0
        opaque = 1.0
    grey = channels <= 2
    rgb = np.repeat(expected[..., :1], 3, axis=2) if grey else expected[..., :3]
    alpha = expected[..., -1:] if channels in (2, 4) else np.full((2, 4, 1), opaque)
    np.testing.assert_allclose(pixels, np.concatenate([rgb, alpha], axis=2), atol=1e-6)


def test_a_texture_extrutool_cannot_decode_is_dropped_with_a_warning(tmp_path):
    """A texture with no source (only a KTX2 or WebP image, through an extension) draws the
    material without that slot; the rest stays."""
    document = empty_document(tmp_path / "no-source.glb")
    usable = _texture(document, _pixels(3))
    document.gltf.textures.append(pygltflib.Texture())
    material = pygltflib.Material(
        name="webp only",
        pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorTexture=pygltflib.TextureInfo(index=1)),
        emissiveTexture=pygltflib.TextureInfo(index=usable),
        emissiveFactor=[1.0, 1.0, 1.0],
    )
    document.gltf.materials.append(material)
    _add_node(document, [_quad(document, material=0), _quad(document, material=0)])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(_saved(document))
    messages = [str(w.message) for w in caught if issubclass(w.category, ExtrutoolWarning)]
    assert len(messages) == 1, messages  # once for the material, not once per primitive
    assert "'webp only'" in messages[0] and "baseColorTexture" in messages[0]
    for primitive in scene.primitives:
        assert primitive.material.base_color_texture is None
        assert primitive.material.emissive_texture.texture == usable
    assert list(scene.textures) == [usable]


def test_extrusion_assets_list_their_material_textures_but_not_the_map(tmp_path):
    emap = extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 64, 64))
    path = tmp_path / "extruded.glb"
    extrutool.save_asset(extrutool.apply(builtin.quad(), emap, depth=0.05), path)
    gltf = pygltflib.GLTF2().load(str(path))
    map_texture = gltf.materials[0].extras["extrutool"]["extrusionMap"]["index"]
    scene = load_scene(path)
    (primitive,) = scene.primitives
    assert primitive.extrusion is not None and primitive.map_pixels is not None
    assert map_texture not in scene.textures
    assert set(scene.textures) == {ref.texture for ref in primitive.material.textures().values()}


# --- vertex data -----------------------------------------------------------------------------


def test_uv_sets_colours_and_tangents_are_read(tmp_path):
    colors = np.array([[0, 0, 0, 255], [255, 0, 0, 128], [0, 255, 0, 0], [0, 0, 255, 255]], np.uint8)
    path = _saved(_one_quad(tmp_path / "attributes.glb", uv_sets=3, COLOR_0=colors, TANGENT=QUAD_TANGENTS))
    mesh = load_scene(path).primitives[0].mesh
    assert len(mesh.uv_sets) == 3
    for n, uvs in enumerate(mesh.uv_sets):
        assert uvs.dtype == np.float32
        np.testing.assert_allclose(uvs, QUAD_UVS + n / 8, atol=1e-7)
    np.testing.assert_allclose(mesh.uvs, QUAD_UVS)  # the extrusion's set: TEXCOORD_0 by default
    assert mesh.colors.dtype == np.float32
    np.testing.assert_allclose(mesh.colors, colors / 255.0, atol=1e-7)
    np.testing.assert_allclose(mesh.tangents, QUAD_TANGENTS)


@pytest.mark.parametrize(
    ("colors", "expected"),
    [
        (np.array([[0.1, 0.2, 0.3]] * 4, np.float32), [0.1, 0.2, 0.3, 1.0]),  # VEC3: alpha 1
        (np.array([[0.5, 0.25, 1.0, 0.75]] * 4, np.float32), [0.5, 0.25, 1.0, 0.75]),
        (np.array([[65535, 0, 32768, 65535]] * 4, np.uint16), [1.0, 0.0, 32768 / 65535, 1.0]),
        (np.array([[255, 51, 0]] * 4, np.uint8), [1.0, 0.2, 0.0, 1.0]),
    ],
)
def test_vertex_colours_become_linear_rgba(tmp_path, colors, expected):
    path = _saved(_one_quad(tmp_path / "colors.glb", COLOR_0=colors))
    got = load_scene(path).primitives[0].mesh.colors
    assert got.shape == (4, 4) and got.dtype == np.float32
    np.testing.assert_allclose(got, np.tile(expected, (4, 1)), atol=1e-6)


def test_at_most_four_uv_sets(tmp_path):
    path = _saved(_one_quad(tmp_path / "five.glb", uv_sets=5))
    mesh = load_scene(path).primitives[0].mesh
    assert len(mesh.uv_sets) == 4 and mesh.colors is None and mesh.tangents is None


def test_uv_sets_end_at_the_first_missing_one(tmp_path):
    document = _one_quad(tmp_path / "gap.glb", uv_sets=1)
    document.gltf.meshes[0].primitives[0].attributes.TEXCOORD_2 = document.add_accessor(QUAD_UVS * 2)
    mesh = load_scene(_saved(document, invalid=True)).primitives[0].mesh  # sets must be consecutive
    assert len(mesh.uv_sets) == 1


def test_tangents_are_made_unit_with_a_sign(tmp_path):
    """What a sloppy exporter writes (long tangents, w 0.5, -3 or 0) arrives exact."""
    sloppy = np.array([[3.0, 0.0, 0.0, 0.5], [0.0, 2.0, 0.0, -3.0], [0.6, 0.8, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    path = _saved(_one_quad(tmp_path / "sloppy.glb", TANGENT=sloppy.astype(np.float32)), invalid=True)
    tangents = load_scene(path).primitives[0].mesh.tangents
    np.testing.assert_allclose(tangents[:3], [[1, 0, 0, 1], [0, 1, 0, -1], [0.6, 0.8, 0, 1]], atol=1e-6)
    # A zero direction becomes some unit vector in the surface's plane (perpendicular to +Z).
    assert abs(np.linalg.norm(tangents[3, :3]) - 1) < 1e-6 and abs(tangents[3, 2]) < 1e-6 and tangents[3, 3] == 1


def _frame_of(mesh, triangle: int) -> tuple[np.ndarray, np.ndarray]:
    """dP/du and dP/dv of one triangle, solved from its positions and UVs (the ground truth)."""
    corners = mesh.indices[triangle]
    edges = (mesh.positions[corners[1:]] - mesh.positions[corners[0]]).astype(np.float64)
    duv = (mesh.uvs[corners[1:]] - mesh.uvs[corners[0]]).astype(np.float64)
    dp_duv = np.linalg.solve(duv, edges)  # rows: dP/du, dP/dv
    return dp_duv[0], dp_duv[1]


@pytest.mark.parametrize(
    ("node", "mirrored"),
    [
        ({}, False),
        ({"scale": [-1.0, 1.0, 1.0]}, True),
        ({"scale": [2.0, -0.5, 3.0], "rotation": [0.0, 0.0, math.sin(0.4), math.cos(0.4)]}, True),
        ({"scale": [-1.0, -1.0, 1.0], "translation": [1.0, 2.0, 3.0]}, False),  # a turn, not a mirror
        ({"rotation": [math.sin(0.6), 0.0, 0.0, math.cos(0.6)], "scale": [1.0, 3.0, 1.0]}, False),
    ],
)
def test_node_transforms_move_tangents_and_mirrors_flip_their_sign(tmp_path, node, mirrored):
    """After any node transform the tangent is along dP/du and w * cross(N, T) along dP/dv, both
    measured on the transformed triangles; a mirror flips w."""
    document = empty_document(tmp_path / "moved.glb")
    _add_node(document, [_quad(document, TANGENT=QUAD_TANGENTS)], **node)
    mesh = load_scene(_saved(document)).primitives[0].mesh
    assert (mesh.tangents[:, 3] == (1.0 if mirrored else -1.0)).all()
    for triangle in range(len(mesh.indices)):
        dp_du, dp_dv = _frame_of(mesh, triangle)
        for vertex in mesh.indices[triangle]:
            tangent, w = mesh.tangents[vertex, :3].astype(np.float64), float(mesh.tangents[vertex, 3])
            np.testing.assert_allclose(tangent, dp_du / np.linalg.norm(dp_du), atol=1e-6)
            bitangent = w * np.cross(mesh.normals[vertex], tangent)
            cosine = bitangent @ dp_dv / np.linalg.norm(dp_dv) / np.linalg.norm(bitangent)
            assert cosine > 0.3, (node, cosine)  # on dP/dv's side (exactly along it when orthogonal)
    # Colours and UV sets are not moved.
    np.testing.assert_allclose(mesh.uv_sets[0], QUAD_UVS)


def test_a_skinned_primitive_loads_in_its_bind_pose(tmp_path):
    document = empty_document(tmp_path / "skinned.glb")
    gltf = document.gltf
    joints = document.add_accessor(np.zeros((4, 4), np.uint8))
    weights = document.add_accessor(np.tile(np.array([1.0, 0.0, 0.0, 0.0], np.float32), (4, 1)))
    primitive = _quad(document)
    primitive.attributes.JOINTS_0, primitive.attributes.WEIGHTS_0 = joints, weights
    gltf.nodes.append(pygltflib.Node(name="bone", translation=[0.0, 0.0, 5.0]))  # moved: skinning would move the quad
    gltf.scenes[0].nodes.append(0)
    gltf.skins.append(pygltflib.Skin(joints=[0]))
    _add_node(document, [primitive], name="skinned", skin=0)
    mesh = load_scene(_saved(document)).primitives[0].mesh
    np.testing.assert_allclose(mesh.positions, QUAD_POSITIONS)


# --- bad input: one InputError each ----------------------------------------------------------


def _pbr(**fields) -> pygltflib.Material:
    return pygltflib.Material(name="bad", pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(**fields))


def _with_texture(slot: str, **info) -> pygltflib.Material:
    """A material named "bad" whose ``slot`` reads texture 0 with ``info`` (texCoord, extensions)."""
    info.setdefault("index", 0)
    if slot in ("baseColorTexture", "metallicRoughnessTexture"):
        return _pbr(**{slot: pygltflib.TextureInfo(**info)})
    kinds = {"normalTexture": pygltflib.NormalMaterialTexture, "occlusionTexture": pygltflib.OcclusionTextureInfo}
    return pygltflib.Material(name="bad", **{slot: kinds.get(slot, pygltflib.TextureInfo)(**info)})


BAD_MATERIALS = [
    (_pbr(baseColorFactor=[1.0, 1.2, 0.0, 1.0]), r"baseColorFactor must be 4 numbers in \[0, 1\]"),
    (_pbr(baseColorFactor=[1.0, 1.0, 1.0]), r"baseColorFactor must be 4 numbers in \[0, 1\]"),
    (_pbr(metallicFactor=1.5), r"metallicFactor must be a number in \[0, 1\], not 1.5"),
    (_pbr(roughnessFactor=-0.25), r"roughnessFactor must be a number in \[0, 1\]"),
    (pygltflib.Material(name="bad", emissiveFactor=[2.0, 0.0, 0.0]), r"emissiveFactor must be 3 numbers in \[0, 1\]"),
    (pygltflib.Material(name="bad", alphaMode="CUTOUT"), "alphaMode must be one of OPAQUE, MASK, BLEND, not 'CUTOUT'"),
    (pygltflib.Material(name="bad", alphaCutoff=-0.5), "alphaCutoff must be a number >= 0"),
    (
        pygltflib.Material(name="bad", extensions={MATERIALS_EMISSIVE_STRENGTH: {"emissiveStrength": -2}}),
        "emissiveStrength must be a number >= 0",
    ),
    (
        pygltflib.Material(name="bad", extensions={MATERIALS_EMISSIVE_STRENGTH: 3}),
        f"extensions.{MATERIALS_EMISSIVE_STRENGTH} must be a JSON object",
    ),
    (pygltflib.Material(name="bad", extensions={MATERIALS_UNLIT: [1]}), "must be a JSON object"),
    (
        pygltflib.Material(name="bad", occlusionTexture=pygltflib.OcclusionTextureInfo(index=0, strength=2.0)),
        r"occlusionTexture.strength must be a number in \[0, 1\]",
    ),
    (_with_texture("baseColorTexture", index=3), r"baseColorTexture.index 3 is not one of the asset's 1 texture"),
    (_with_texture("emissiveTexture", texCoord=4), r"emissiveTexture.texCoord must be 0 to 3 .*not 4"),
    (
        _with_texture("normalTexture", extensions={TEXTURE_TRANSFORM: {"texCoord": 7}}),
        rf"normalTexture.extensions.{TEXTURE_TRANSFORM}.texCoord must be 0 to 3",
    ),
    (
        _with_texture("occlusionTexture", extensions={TEXTURE_TRANSFORM: {"offset": [1.0]}}),
        "offset must be 2 finite numbers",
    ),
    (
        _with_texture("metallicRoughnessTexture", extensions={TEXTURE_TRANSFORM: {"rotation": "quarter"}}),
        "rotation must be a finite number, not 'quarter'",
    ),
    (_with_texture("emissiveTexture", extensions={TEXTURE_TRANSFORM: {"scale": [1, None]}}), "scale must be 2 finite"),
]


@pytest.mark.parametrize(("material", "problem"), BAD_MATERIALS)
def test_bad_materials_are_one_clear_error(tmp_path, material, problem):
    document = _one_quad(tmp_path / "bad.glb", material)
    _texture(document, _pixels(4))
    path = _saved(document, invalid=True)
    with pytest.raises(InputError, match=problem) as error:
        load_scene(path)
    assert error.value.path == str(path) and "material 0 'bad'" in error.value.message


@pytest.mark.parametrize(
    ("sampler", "problem"),
    [
        ({"wrapS": 1234}, "texture 0's sampler 0: wrapS 1234 is not a glTF wrap mode"),
        ({"wrapT": LINEAR}, f"wrapT {LINEAR} is not a glTF wrap mode"),
        ({"magFilter": LINEAR_MIPMAP_NEAREST}, f"magFilter {LINEAR_MIPMAP_NEAREST} is not a glTF magFilter"),
        ({"minFilter": 1}, "minFilter 1 is not a glTF minFilter"),
        (None, "texture 0's sampler 4 is not one of the asset's 0"),
    ],
)
def test_bad_samplers_are_one_clear_error(tmp_path, sampler, problem):
    document = _one_quad(tmp_path / "sampler.glb", _with_texture("baseColorTexture"))
    if sampler is None:
        _texture(document, _pixels(4), sampler=4)
    else:
        document.gltf.samplers.append(pygltflib.Sampler(**sampler))
        _texture(document, _pixels(4), sampler=0)
    path = _saved(document, invalid=True)
    with pytest.raises(InputError, match=problem) as error:
        load_scene(path)
    assert "material 0 'bad'" in error.value.message


def test_a_material_reading_a_uv_set_the_primitive_lacks(tmp_path):
    document = _one_quad(tmp_path / "lacks.glb", _with_texture("occlusionTexture", texCoord=1), uv_sets=1)
    _texture(document, _pixels(4))
    path = _saved(document, invalid=True)
    with pytest.raises(InputError, match=r"primitive quad/0: material 0 'bad' reads TEXCOORD_1 \(occlusionTexture\)"):
        load_scene(path)
    # The same material on a primitive with the set is fine.
    document = _one_quad(tmp_path / "has.glb", _with_texture("occlusionTexture", texCoord=1), uv_sets=2)
    _texture(document, _pixels(4))
    assert load_scene(_saved(document)).primitives[0].material.occlusion_texture.tex_coord == 1


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (lambda d, a: setattr(a, "COLOR_0", d.add_accessor(np.full((4, 4), 9, np.uint8))), "COLOR_0 must be floats"),
        (
            lambda d, a: setattr(a, "COLOR_0", d.add_accessor(np.ones((3, 4), np.float32))),
            r"attributes of different lengths \(COLOR_0: 3, POSITION: 4\)",
        ),
        (
            lambda d, a: setattr(a, "TEXCOORD_1", d.add_accessor(np.ones((5, 2), np.float32))),
            r"attributes of different lengths \(TEXCOORD_1: 5, POSITION: 4\)",
        ),
        (
            lambda d, a: setattr(a, "TANGENT", d.add_accessor(np.full((4, 4), np.nan, np.float32))),
            "NaN or infinite TANGENT values",
        ),
        (
            lambda d, a: setattr(a, "TEXCOORD_1", d.add_accessor(np.full((4, 2), np.inf, np.float32))),
            "NaN or infinite TEXCOORD_1 values",
        ),
        (lambda d, a: setattr(a, "TANGENT", d.add_accessor(np.ones((4, 3), np.float32))), "TANGENT must be VEC4"),
        (
            lambda d, a: setattr(a, "COLOR_0", d.add_accessor(np.ones((4, 2), np.float32))),
            "must be VEC3 or VEC4, not VEC2",
        ),
    ],
)
def test_bad_vertex_data_is_one_clear_error(tmp_path, change, problem):
    document = _one_quad(tmp_path / "vertices.glb")
    change(document, document.gltf.meshes[0].primitives[0].attributes)
    path = _saved(document, invalid=True)
    with pytest.raises(InputError, match=problem) as error:
        load_scene(path)
    assert error.value.path == str(path) and "primitive quad/0" in error.value.message


@pytest.mark.parametrize("broken", ["bytes", "index"])
def test_a_texture_that_does_not_decode_names_its_material_and_slot(tmp_path, broken):
    document = _one_quad(tmp_path / "broken.glb", _with_texture("baseColorTexture"))
    if broken == "bytes":
        view = document.add_view(b"\x89PNG\r\n\x1a\n" + b"not a png at all" * 4)
        document.gltf.images.append(pygltflib.Image(bufferView=view, mimeType="image/png"))
        document.gltf.textures.append(pygltflib.Texture(source=0))
    else:
        document.gltf.textures.append(pygltflib.Texture(source=5))
    path = _saved(document, invalid=True)
    with pytest.raises(
        InputError, match=r"material 0 'bad': pbrMetallicRoughness.baseColorTexture texture 0: "
    ) as error:
        load_scene(path)
    assert ("image index 5" in error.value.message) == (broken == "index")
