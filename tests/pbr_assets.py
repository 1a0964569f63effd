"""Analytic scenes for the shading tests and their glTF files: a finely tessellated UV sphere and
flat quads (grids), built as :mod:`tests.brdf_reference` scenes and written, value for value, as
glTF 2.0 with pygltflib (the preview renders the file; the reference evaluates the arrays)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pygltflib

from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import Document, empty_document

from .brdf_reference import Material, MeshPrimitive, PbrScene, Texture, TextureSlot

UNLIT = "KHR_materials_unlit"
EMISSIVE_STRENGTH = "KHR_materials_emissive_strength"
TEXTURE_TRANSFORM = "KHR_texture_transform"


# --- Geometry -------------------------------------------------------------------------------


def uv_sphere(
    material: Material,
    *,
    radius: float = 0.8,
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0),
    segments: int = 64,
    rings: int = 32,
    colors: bool = False,
    tangents: bool = False,
) -> MeshPrimitive:
    """A UV sphere: u round from the back (u = 0.5 faces +Z), v from the top pole (v = 0) down,
    so a texture shows upright from the front. Radial normals; TANGENT along dP/du (w = +1:
    the bitangent points up the image); COLOR_0 a smooth function of the direction."""
    u = np.linspace(0.0, 1.0, segments + 1)
    v = np.linspace(0.0, 1.0, rings + 1)
    uu, vv = np.meshgrid(u, v)  # rows: rings from the top
    phi, theta = 2.0 * math.pi * (uu - 0.5), math.pi * vv
    direction = np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), np.sin(theta) * np.cos(phi)], axis=-1)
    positions = (np.asarray(centre) + radius * direction).reshape(-1, 3)
    normals = direction.reshape(-1, 3)
    uvs = np.stack([uu, vv], axis=-1).reshape(-1, 2)
    columns = segments + 1
    faces = []
    for ring in range(rings):
        for segment in range(segments):
            a, b = ring * columns + segment, ring * columns + segment + 1
            c, d = a + columns, b + columns
            if ring > 0:  # the top ring's quads are triangles (their upper corners are the pole)
                faces.append((a, c, b))
            if ring < rings - 1:
                faces.append((b, c, d))
    tangent = None
    if tangents:
        along = np.stack([np.cos(phi), np.zeros_like(phi), -np.sin(phi)], axis=-1).reshape(-1, 3)
        tangent = np.concatenate([along, np.ones((len(along), 1))], axis=1)
    color = None
    if colors:
        color = np.concatenate([0.55 + 0.45 * normals[:, [0, 1, 2]] * [1, -1, 1], np.ones((len(normals), 1))], axis=1)
        color = np.clip(color, 0.0, 1.0)
    return MeshPrimitive(positions, normals, np.array(faces), material, (uvs,), color, tangent)


def quad(
    material: Material,
    *,
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0),
    u_axis: tuple[float, float, float] = (1.6, 0.0, 0.0),
    up_axis: tuple[float, float, float] = (0.0, 1.6, 0.0),
    cells: int = 4,
    second_uvs: bool = False,
    tangents: bool = False,
    mirror_u: bool = False,
    colors: np.ndarray | None = None,
) -> MeshPrimitive:
    """A flat square grid of ``cells`` x ``cells`` quads: u along ``u_axis`` over its whole
    width, v down ``up_axis`` (v = 0 at its top edge), so a texture shows upright; the normal is
    u_axis x up_axis. TEXCOORD_1 (``second_uvs``): another affine map, turned and scaled.
    TANGENT along dP/du with w = +1; ``mirror_u`` runs TEXCOORD_0's u the other way (a mirrored
    half of a symmetric model), with TANGENT along the new dP/du and w = -1, as MikkTSpace gives
    there, so the bitangent still points up the image. ``colors``: COLOR_0 at the four corners (top-left, top-right,
    bottom-right, bottom-left), interpolated over the grid."""
    u_vec, up_vec = np.asarray(u_axis, np.float64), np.asarray(up_axis, np.float64)
    normal = np.cross(u_vec, up_vec)
    normal /= np.linalg.norm(normal)
    steps = np.linspace(0.0, 1.0, cells + 1)
    uu, vv = np.meshgrid(steps, steps)
    uvs = np.stack([uu, vv], axis=-1).reshape(-1, 2)
    positions = np.asarray(centre) + (uvs[:, :1] - 0.5) * u_vec + (0.5 - uvs[:, 1:]) * up_vec
    faces = []
    columns = cells + 1
    for row in range(cells):
        for column in range(cells):
            a = row * columns + column
            b, c, d = a + 1, a + columns, a + columns + 1
            faces += [(a, c, d), (a, d, b)]
    faces = np.array(faces)
    corners = positions[faces]
    if (np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]) @ normal < 0).any():
        faces = faces[:, ::-1]  # counter-clockwise seen from the normal's side
    uv_sets = [uvs * [-1.0, 1.0] + [1.0, 0.0] if mirror_u else uvs]
    if second_uvs:
        uv_sets.append(uvs @ np.array([[0.6, -0.35], [0.35, 0.6]]) + [0.1, 0.45])
    tangent = None
    if tangents:
        along = u_vec / np.linalg.norm(u_vec)
        tangent = np.tile(np.append(-along, -1.0) if mirror_u else np.append(along, 1.0), (len(positions), 1))
    color = None
    if colors is not None:
        top_left, top_right, bottom_right, bottom_left = np.asarray(colors, np.float64)
        u, v = uvs[:, :1], uvs[:, 1:]
        color = (top_left * (1 - u) + top_right * u) * (1 - v) + (bottom_left * (1 - u) + bottom_right * u) * v
    normals = np.tile(normal, (len(positions), 1))
    return MeshPrimitive(positions, normals, faces, material, tuple(uv_sets), color, tangent)


# --- Textures -------------------------------------------------------------------------------


def random_texture(
    seed: int, size: tuple[int, int] = (8, 8), *, alpha: tuple[int, int] = (255, 255), **sampler
) -> Texture:
    """Random RGBA8 texels, ``size`` as (width, height); alpha uniform in the ``alpha`` range."""
    rng = np.random.default_rng(seed)
    width, height = size
    pixels = rng.integers(0, 256, size=(height, width, 4), dtype=np.uint8)
    pixels[..., 3] = rng.integers(alpha[0], alpha[1] + 1, size=(height, width), dtype=np.uint8)
    return Texture(pixels, **sampler)


def normal_texture(seed: int, size: tuple[int, int] = (8, 8), *, tilt: float = 0.45, **sampler) -> Texture:
    """A tangent-space normal map: random unit normals within ``tilt`` (x, y) of straight up."""
    rng = np.random.default_rng(seed)
    width, height = size
    xy = rng.uniform(-tilt, tilt, size=(height, width, 2))
    z = np.sqrt(1.0 - np.minimum((xy**2).sum(axis=-1, keepdims=True), 0.95))
    normal = np.concatenate([xy, z], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    pixels = np.full((height, width, 4), 255, np.uint8)
    pixels[..., :3] = np.round((normal * 0.5 + 0.5) * 255.0).astype(np.uint8)
    return Texture(pixels, **sampler)


# --- glTF writing ---------------------------------------------------------------------------


class _Writer:
    """One document; textures written once however many slots share them."""

    def __init__(self, path: Path) -> None:
        self.document: Document = empty_document(path)
        self.textures: dict[int, int] = {}

    def use(self, extension: str) -> None:
        self.document.use_extension(extension)

    def texture(self, texture: Texture) -> int:
        key = id(texture)
        if key not in self.textures:
            gltf = self.document.gltf
            image = self.document.add_png(np.ascontiguousarray(texture.pixels), f"texture{len(self.textures)}")
            gltf.samplers.append(
                pygltflib.Sampler(
                    magFilter=texture.mag_filter,
                    minFilter=texture.min_filter,
                    wrapS=texture.wrap[0],
                    wrapT=texture.wrap[1],
                )
            )
            gltf.textures.append(pygltflib.Texture(source=image, sampler=len(gltf.samplers) - 1))
            self.textures[key] = len(gltf.textures) - 1
        return self.textures[key]

    def slot(self, slot: TextureSlot, kind: type = pygltflib.TextureInfo, **fields) -> pygltflib.TextureInfo:
        info = kind(index=self.texture(slot.texture), texCoord=slot.tex_coord, **fields)
        if slot.transformed:
            self.use(TEXTURE_TRANSFORM)
            transform = {"offset": list(slot.offset), "rotation": slot.rotation, "scale": list(slot.scale)}
            if slot.transform_tex_coord is not None:
                transform["texCoord"] = slot.transform_tex_coord
            info.extensions = {TEXTURE_TRANSFORM: transform}
        return info

    def material(self, material: Material) -> int:
        pbr = pygltflib.PbrMetallicRoughness(
            baseColorFactor=list(material.base_color),
            metallicFactor=material.metallic,
            roughnessFactor=material.roughness,
        )
        if material.base_color_texture is not None:
            pbr.baseColorTexture = self.slot(material.base_color_texture)
        if material.metallic_roughness_texture is not None:
            pbr.metallicRoughnessTexture = self.slot(material.metallic_roughness_texture)
        written = pygltflib.Material(
            pbrMetallicRoughness=pbr,
            emissiveFactor=list(material.emissive),
            alphaMode=material.alpha_mode,
            alphaCutoff=material.alpha_cutoff if material.alpha_mode == "MASK" else None,
            doubleSided=material.double_sided,
        )
        if material.normal_texture is not None:
            written.normalTexture = self.slot(
                material.normal_texture, pygltflib.NormalMaterialTexture, scale=material.normal_scale
            )
        if material.occlusion_texture is not None:
            written.occlusionTexture = self.slot(
                material.occlusion_texture, pygltflib.OcclusionTextureInfo, strength=material.occlusion_strength
            )
        if material.emissive_texture is not None:
            written.emissiveTexture = self.slot(material.emissive_texture)
        extensions = {}
        if material.unlit:
            extensions[UNLIT] = {}
        if material.emissive_strength != 1.0:
            extensions[EMISSIVE_STRENGTH] = {"emissiveStrength": material.emissive_strength}
        for name in extensions:
            self.use(name)
        written.extensions = extensions
        self.document.gltf.materials.append(written)
        return len(self.document.gltf.materials) - 1

    def primitive(self, primitive: MeshPrimitive, name: str) -> None:
        document = self.document
        attributes = pygltflib.Attributes(
            POSITION=document.add_accessor(primitive.positions, bounds=True),
            NORMAL=document.add_accessor(primitive.normals),
        )
        for number, uvs in enumerate(primitive.uvs):
            setattr(attributes, f"TEXCOORD_{number}", document.add_accessor(uvs))
        if primitive.colors is not None:
            attributes.COLOR_0 = document.add_accessor(primitive.colors)
        if primitive.tangents is not None:
            attributes.TANGENT = document.add_accessor(primitive.tangents)
        index_type = np.uint16 if len(primitive.positions) < 65535 else np.uint32
        indices = document.add_accessor(primitive.indices.reshape(-1).astype(index_type), target=ELEMENT_ARRAY_BUFFER)
        gltf = document.gltf
        mesh = pygltflib.Primitive(attributes=attributes, indices=indices, material=self.material(primitive.material))
        gltf.meshes.append(pygltflib.Mesh(name=name, primitives=[mesh]))
        gltf.nodes.append(pygltflib.Node(mesh=len(gltf.meshes) - 1, name=name))
        gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)


def write_scene(scene: PbrScene, path: Path) -> Path:
    """``scene`` as a .glb: one node (identity transform) and mesh per primitive, its values as
    the reference holds them (float32 attributes, lossless PNG textures)."""
    writer = _Writer(path)
    for number, primitive in enumerate(scene.primitives):
        writer.primitive(primitive, f"primitive{number}")
    return writer.document.save(path)
