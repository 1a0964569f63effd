"""CPU ground truth for the preview's glTF shading: docs/rendering.md, "Shading: glTF materials",
evaluated again in numpy, independently of the renderer.

A scene here is plain arrays (:class:`PbrScene`: world-space triangle meshes with their glTF
materials); ``tests/pbr_assets.py`` writes the same values as a glTF file for the preview. The
reference casts a ray through every pixel centre of the preview's camera (its parameters,
projected by tests/camera_math.py: a look-at view, vertical field of view, image row 0 at the
top), intersects the very triangles the asset holds, and interpolates the vertex
attributes with the barycentrics of the 3-D hit point, which is what GL's perspective-correct
interpolation computes. Textures are sampled like a GL texture unit on its base level (the test
scenes magnify every texture, so mipmaps never enter), with the sampler's wrap modes and
magnification filter, sRGB-decoded before filtering for base colour and emissive. Then the
shading formulas, the sRGB encode, 8 bits, and the alpha modes.

:func:`render_reference` also says which pixels a comparison must leave out: those within two
pixels of a silhouette or of a change of surface (another primitive, a crease group, a back
face), next to a jump the image has by design (a nearest-filtered texel's edge, a MASK cutoff),
and where a texture would be minified (the GPU would read mipmaps there).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from .camera_math import CameraParameters, pinhole, pixel_rays

# glTF sampler codes (the OpenGL enums).
NEAREST, LINEAR = 9728, 9729
REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT = 10497, 33071, 33648

# The lights and clamps of docs/rendering.md.
KEY_IRRADIANCE = 2.6
SKY = 0.35
GROUND = 0.10
MIN_ROUGHNESS = 0.03
MIN_NDOTV = 1e-4

#: Pixels this close to a silhouette or a change of surface are not compared.
SILHOUETTE_MARGIN = 2
#: Pixels this close to a jump the image has by design (nearest texels, MASK cutoff) are not compared.
JUMP_MARGIN = 1
#: A texture read whose footprint is above this many texels per pixel may be minified on the GPU
#: (GL magnifies up to 1; the margin covers GL's 2 x 2 quad derivatives).
MAX_TEXELS_PER_PIXEL = 0.75

_TILE = 16  # pixels per side of the ray caster's tiles


# --- Scenes --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Texture:
    """An RGBA8 image (row 0 is v = 0, glTF's top-left origin) and its sampler."""

    pixels: np.ndarray  # H x W x 4 uint8
    wrap: tuple[int, int] = (REPEAT, REPEAT)  # S (u), T (v)
    mag_filter: int | None = None  # None: the sampler names none (LINEAR)
    min_filter: int | None = None

    def __post_init__(self) -> None:
        if self.pixels.dtype != np.uint8 or self.pixels.ndim != 3 or self.pixels.shape[2] != 4:
            raise ValueError("a texture is H x W x 4 uint8")

    @property
    def magnifies_nearest(self) -> bool:
        return self.mag_filter == NEAREST


@dataclass(frozen=True)
class TextureSlot:
    """A material's reference to a texture: its UV set and ``KHR_texture_transform``."""

    texture: Texture
    tex_coord: int = 0
    offset: tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0  # radians
    scale: tuple[float, float] = (1.0, 1.0)
    transform_tex_coord: int | None = None  # KHR_texture_transform's texCoord override

    @property
    def transformed(self) -> bool:
        return (
            self.offset != (0.0, 0.0)
            or self.rotation != 0.0
            or self.scale != (1.0, 1.0)
            or self.transform_tex_coord is not None
        )

    @property
    def uv_set(self) -> int:
        return self.tex_coord if self.transform_tex_coord is None else self.transform_tex_coord

    def matrix(self) -> np.ndarray:
        return uv_transform(self.offset, self.rotation, self.scale)


@dataclass(frozen=True)
class Material:
    """A glTF metallic-roughness material (the specification's defaults)."""

    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    metallic: float = 1.0
    roughness: float = 1.0
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emissive_strength: float = 1.0  # KHR_materials_emissive_strength
    normal_scale: float = 1.0
    occlusion_strength: float = 1.0
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    unlit: bool = False  # KHR_materials_unlit
    base_color_texture: TextureSlot | None = None
    metallic_roughness_texture: TextureSlot | None = None
    normal_texture: TextureSlot | None = None
    occlusion_texture: TextureSlot | None = None
    emissive_texture: TextureSlot | None = None

    def slots(self) -> dict[str, TextureSlot]:
        names = ("base_color", "metallic_roughness", "normal", "occlusion", "emissive")
        return {name: slot for name in names if (slot := getattr(self, f"{name}_texture")) is not None}


@dataclass(frozen=True, eq=False)
class MeshPrimitive:
    """One triangle list in world space, as the asset stores it (float32 values)."""

    positions: np.ndarray  # N x 3
    normals: np.ndarray  # N x 3, unit
    indices: np.ndarray  # M x 3, counter-clockwise seen from the front
    material: Material
    uvs: tuple[np.ndarray, ...] = ()  # TEXCOORD_0, TEXCOORD_1, ...: N x 2 each
    colors: np.ndarray | None = None  # COLOR_0: N x 4 linear
    tangents: np.ndarray | None = None  # TANGENT: N x 4 (unit xyz, w = +-1)
    #: Per triangle: the smooth surface it belongs to (a box's face); a change is a silhouette.
    groups: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_field = object.__setattr__
        set_field(self, "positions", np.asarray(self.positions, np.float32).reshape(-1, 3))
        set_field(self, "normals", np.asarray(self.normals, np.float32).reshape(-1, 3))
        set_field(self, "indices", np.asarray(self.indices, np.int64).reshape(-1, 3))
        set_field(self, "uvs", tuple(np.asarray(uv, np.float32).reshape(-1, 2) for uv in self.uvs))
        for name, width in (("colors", 4), ("tangents", 4)):
            if getattr(self, name) is not None:
                set_field(self, name, np.asarray(getattr(self, name), np.float32).reshape(-1, width))
        groups = np.zeros(len(self.indices), np.int64) if self.groups is None else np.asarray(self.groups, np.int64)
        set_field(self, "groups", groups)
        count = len(self.positions)
        arrays = [self.normals, *self.uvs, *(a for a in (self.colors, self.tangents) if a is not None)]
        if any(len(a) != count for a in arrays) or len(groups) != len(self.indices):
            raise ValueError("a primitive's attributes must all have one entry per vertex")
        needed = max((slot.uv_set + 1 for slot in self.material.slots().values()), default=0)
        if needed > len(self.uvs):
            raise ValueError(f"the material reads TEXCOORD_{needed - 1}, the primitive has {len(self.uvs)} UV sets")

    @property
    def bounds_centre(self) -> np.ndarray:
        return (self.positions.min(axis=0).astype(np.float64) + self.positions.max(axis=0)) / 2.0


@dataclass(frozen=True)
class PbrScene:
    primitives: tuple[MeshPrimitive, ...]


# --- Colour and texture sampling -----------------------------------------------------------


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """The exact piecewise sRGB curve, encoded [0, 1] to linear."""
    c = np.asarray(encoded, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The exact piecewise sRGB curve, linear [0, 1] to encoded."""
    c = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1.0 / 2.4) - 0.055)


def uv_transform(offset: Sequence[float], rotation: float, scale: Sequence[float]) -> np.ndarray:
    """``KHR_texture_transform`` as a 2 x 3 matrix, T(offset) R(rotation) S(scale).

    The rotation is the one the extension's example means ("offset [0, 1], rotation pi/2, scale
    0.5 uses the lower left quadrant, rotated"): u' = cos u + sin v, v' = -sin u + cos v, counter-
    clockwise in glTF's v-down UV space (the extension's GLSL, read as rows; cesium-native and
    three.js apply it so)."""
    c, s = math.cos(rotation), math.sin(rotation)
    sx, sy = scale
    return np.array([[c * sx, s * sy, offset[0]], [-s * sx, c * sy, offset[1]]], np.float64)


def apply_uv_transform(matrix: np.ndarray, uv: np.ndarray) -> np.ndarray:
    return uv @ matrix[:, :2].T + matrix[:, 2]


def wrap_texel(index: np.ndarray, size: int, mode: int) -> np.ndarray:
    """Integer texel indices wrapped as GL does (GL 4.6, table 8.20)."""
    if mode == REPEAT:
        return np.mod(index, size)
    if mode == CLAMP_TO_EDGE:
        return np.clip(index, 0, size - 1)
    if mode == MIRRORED_REPEAT:
        period = np.mod(index, 2 * size)
        return np.where(period < size, period, 2 * size - 1 - period)
    raise ValueError(f"unknown wrap mode {mode}")


def texel_values(texture: Texture, srgb: bool) -> np.ndarray:
    """The texture's texels as the texture unit reads them before filtering: RGB decoded from
    sRGB for an SRGB8_ALPHA8 texture, alpha and linear textures as value / 255."""
    values = texture.pixels.astype(np.float64) / 255.0
    if srgb:
        values[..., :3] = srgb_decode(values[..., :3])
    return values


def sample(texture: Texture, uv: np.ndarray, *, srgb: bool = False) -> np.ndarray:
    """RGBA of ``texture`` at ``uv`` (... x 2, after any transform), magnified: the sampler's
    magnification filter on the base level, texel centres at (i + 0.5) / W, row 0 at v = 0."""
    texels = texel_values(texture, srgb)
    height, width = texels.shape[:2]
    wrap_s, wrap_t = texture.wrap
    x = np.asarray(uv[..., 0], np.float64) * width
    y = np.asarray(uv[..., 1], np.float64) * height
    if texture.magnifies_nearest:
        column = wrap_texel(np.floor(x).astype(np.int64), width, wrap_s)
        row = wrap_texel(np.floor(y).astype(np.int64), height, wrap_t)
        return texels[row, column]
    x0, y0 = np.floor(x - 0.5), np.floor(y - 0.5)
    fx, fy = (x - 0.5 - x0)[..., None], (y - 0.5 - y0)[..., None]
    c0 = wrap_texel(x0.astype(np.int64), width, wrap_s)
    c1 = wrap_texel(x0.astype(np.int64) + 1, width, wrap_s)
    r0 = wrap_texel(y0.astype(np.int64), height, wrap_t)
    r1 = wrap_texel(y0.astype(np.int64) + 1, height, wrap_t)
    top = texels[r0, c0] * (1 - fx) + texels[r0, c1] * fx
    bottom = texels[r1, c0] * (1 - fx) + texels[r1, c1] * fx
    return top * (1 - fy) + bottom * fy


def nearest_texel_id(texture: Texture, uv: np.ndarray) -> np.ndarray:
    """Which texel a nearest-filtered read at ``uv`` takes (one integer per read)."""
    height, width = texture.pixels.shape[:2]
    column = wrap_texel(np.floor(uv[..., 0] * width).astype(np.int64), width, texture.wrap[0])
    row = wrap_texel(np.floor(uv[..., 1] * height).astype(np.int64), height, texture.wrap[1])
    return row * width + column


# --- Camera rays and the ray cast ----------------------------------------------------------


def _screen_boxes(camera: CameraParameters, size: tuple[int, int], corners: np.ndarray) -> np.ndarray:
    """Per triangle (T x 3 x 3 world corners), its pixel box (x0, x1, y0, y1) in pixel-centre
    units; triangles reaching behind the eye get the whole image (they are not culled)."""
    width, height = size
    view = pinhole(camera, size)
    offset = corners - view.eye
    depth = offset @ view.forward
    safe = np.maximum(depth, 1e-9)
    column = (offset @ view.right / safe / view.half_width + 1.0) / 2.0 * width - 0.5
    row = (1.0 - offset @ view.up / safe / view.half_height) / 2.0 * height - 0.5
    boxes = np.stack([column.min(axis=1), column.max(axis=1), row.min(axis=1), row.max(axis=1)], axis=1)
    behind = (depth <= 1e-6).any(axis=1)
    boxes[behind] = (-np.inf, np.inf, -np.inf, np.inf)
    return boxes


@dataclass(frozen=True)
class Hits:
    """Where one primitive's triangles meet the pixel rays (its nearest drawn hit per pixel)."""

    hit: np.ndarray  # H x W bool
    distance: np.ndarray  # H x W ray parameter (inf where no hit)
    triangle: np.ndarray  # H x W triangle index (-1 where no hit)
    barycentric: np.ndarray  # H x W x 3 weights of the triangle's corners
    front: np.ndarray  # H x W: the triangle faces the eye (GL's gl_FrontFacing)


def cast(primitive: MeshPrimitive, camera: CameraParameters, size: tuple[int, int]) -> Hits:
    """Intersect every pixel-centre ray with the primitive's triangles (Möller-Trumbore, in
    float64, tile by tile against the triangles whose screen box touches the tile). Back faces
    are culled unless the material is double-sided, as the preview culls them."""
    width, height = size
    eye, directions = pixel_rays(camera, size)
    corners = primitive.positions.astype(np.float64)[primitive.indices]
    v0, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    boxes = _screen_boxes(camera, size, corners)
    s = eye - v0
    q = np.cross(s, e1)
    t_numerator = np.einsum("ij,ij->i", e2, q)
    distance = np.full((height, width), np.inf)
    triangle = np.full((height, width), -1, np.int64)
    barycentric = np.zeros((height, width, 3))
    front = np.zeros((height, width), bool)
    for top in range(0, height, _TILE):
        for left in range(0, width, _TILE):
            bottom, right = min(top + _TILE, height), min(left + _TILE, width)
            near = np.flatnonzero(
                (boxes[:, 1] >= left - 1) & (boxes[:, 0] <= right) & (boxes[:, 3] >= top - 1) & (boxes[:, 2] <= bottom)
            )
            if not len(near):
                continue
            rays = directions[top:bottom, left:right].reshape(-1, 3)
            p = np.cross(rays[:, None, :], e2[None, near])
            det = np.einsum("tk,rtk->rt", e1[near], p)
            usable = np.abs(det) > 1e-15
            inverse = np.where(usable, 1.0 / np.where(usable, det, 1.0), 0.0)
            u = np.einsum("tk,rtk->rt", s[near], p) * inverse
            v = (rays @ q[near].T) * inverse
            t = t_numerator[near][None, :] * inverse
            facing = det > 0  # det = -dot(ray, cross(e1, e2)): the front faces the eye
            valid = usable & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
            if not primitive.material.double_sided:
                valid &= facing
            t = np.where(valid, t, np.inf)
            best = np.argmin(t, axis=1)
            rows = np.arange(len(rays))
            best_t = t[rows, best]
            found = np.isfinite(best_t)
            tile = (slice(top, bottom), slice(left, right))
            shape = (bottom - top, right - left)
            distance[tile] = best_t.reshape(shape)
            triangle[tile] = np.where(found, near[best], -1).reshape(shape)
            bu, bv = u[rows, best], v[rows, best]
            barycentric[tile] = np.stack([1 - bu - bv, bu, bv], axis=-1).reshape(*shape, 3)
            front[tile] = (facing[rows, best] & found).reshape(shape)
    hit = triangle >= 0
    barycentric[~hit] = 0.0
    return Hits(hit, distance, triangle, barycentric, front)


# --- Surface attributes at the hits ---------------------------------------------------------


@dataclass(frozen=True)
class Surface:
    """Interpolated vertex attributes at a primitive's hits (flattened: one row per hit pixel)."""

    pixels: np.ndarray  # K flat pixel indices
    position: np.ndarray  # K x 3
    normal: np.ndarray  # K x 3, unit, flipped on back faces of double-sided materials
    uvs: tuple[np.ndarray, ...]  # K x 2 per UV set
    color: np.ndarray  # K x 4 (1 without COLOR_0)
    tangent: np.ndarray | None  # K x 4 interpolated TANGENT
    front: np.ndarray  # K bool
    triangle: np.ndarray  # K


def _interpolate(values: np.ndarray, indices: np.ndarray, triangle: np.ndarray, weights: np.ndarray) -> np.ndarray:
    corners = values.astype(np.float64)[indices[triangle]]  # K x 3 x C
    return np.einsum("kc,kcd->kd", weights, corners)


def _normalize(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-30)


def surface_at(primitive: MeshPrimitive, hits: Hits) -> Surface:
    """The primitive's vertex attributes at its hits, weighted by the hits' barycentrics."""
    pixels = np.flatnonzero(hits.hit)
    triangle = hits.triangle.reshape(-1)[pixels]
    weights = hits.barycentric.reshape(-1, 3)[pixels]
    front = hits.front.reshape(-1)[pixels]

    def interpolate(values: np.ndarray) -> np.ndarray:
        return _interpolate(values, primitive.indices, triangle, weights)

    normal = _normalize(interpolate(primitive.normals))
    normal = np.where(front[:, None], normal, -normal)  # only double-sided back faces get here
    colors = primitive.colors
    color = interpolate(colors) if colors is not None else np.ones((len(pixels), 4))
    tangent = interpolate(primitive.tangents) if primitive.tangents is not None else None
    return Surface(
        pixels=pixels,
        position=interpolate(primitive.positions),
        normal=normal,
        uvs=tuple(interpolate(uv) for uv in primitive.uvs),
        color=color,
        tangent=tangent,
        front=front,
        triangle=triangle,
    )


def triangle_uv_derivatives(primitive: MeshPrimitive, uv_set: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per triangle, dP/du and dP/dv (world per UV unit) of the affine map of ``uv_set`` (the
    transformed UVs of the normal texture): what screen derivatives of the position and of
    those UVs give on a flat triangle."""
    corners = primitive.positions.astype(np.float64)[primitive.indices]
    uv = uv_set[primitive.indices]
    edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=-1)  # T x 3 x 2
    uv_edges = np.stack([uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]], axis=-1)  # T x 2 x 2
    frame = edges @ np.linalg.inv(uv_edges)  # T x 3 x 2: columns dP/du, dP/dv
    return frame[..., 0], frame[..., 1]


# --- Shading --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Shaded:
    """A primitive's shaded hits: linear colour (clamped), alpha, and MASK's discards."""

    pixels: np.ndarray  # K flat pixel indices
    color: np.ndarray  # K x 3 linear, clamped to [0, 1]
    alpha: np.ndarray  # K
    discarded: np.ndarray  # K bool
    nearest_texels: dict[str, np.ndarray]  # per nearest-filtered slot, K texel numbers (jumps by design)
    uv: dict[str, np.ndarray]  # per slot, K x 2 transformed UVs


def hemi(direction: np.ndarray) -> np.ndarray:
    """The hemisphere ambient's radiance towards ``direction`` (grey: one value per row)."""
    return GROUND + (SKY - GROUND) * (0.5 + 0.5 * direction[..., 1])


def env_brdf_approx(roughness: np.ndarray, n_dot_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Karis' analytic fit of the split-sum environment BRDF: (A, B)."""
    r = roughness[..., None] * np.array([-1.0, -0.0275, -0.572, 0.022]) + np.array([1.0, 0.0425, 1.04, -0.04])
    a = np.minimum(r[..., 0] ** 2, 2.0 ** (-9.28 * n_dot_v)) * r[..., 0] + r[..., 1]
    return a * -1.04 + r[..., 2], a * 1.04 + r[..., 3]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", a, b)


def shade(
    primitive: MeshPrimitive,
    surface: Surface,
    eye: np.ndarray,
    lights: np.ndarray,
    *,
    min_roughness: float = MIN_ROUGHNESS,
) -> Shaded:
    """The docs' shading of one primitive's hits. ``lights``: L x 3 unit directions towards the
    lights. Another ``min_roughness`` is a deliberately wrong variant for the tests."""
    material = primitive.material
    count = len(surface.pixels)
    slots = material.slots()
    uv = {name: apply_uv_transform(slot.matrix(), surface.uvs[slot.uv_set]) for name, slot in slots.items()}
    read = {
        name: sample(slot.texture, uv[name], srgb=name in ("base_color", "emissive")) for name, slot in slots.items()
    }
    nearest_texels = {
        name: nearest_texel_id(slot.texture, uv[name]) for name, slot in slots.items() if slot.texture.magnifies_nearest
    }

    base = np.broadcast_to(np.asarray(material.base_color, np.float64), (count, 4)) * surface.color
    if "base_color" in read:
        base = base * read["base_color"]
    metallic = np.full(count, float(material.metallic))
    roughness = np.full(count, float(material.roughness))
    if "metallic_roughness" in read:
        metallic = metallic * read["metallic_roughness"][:, 2]
        roughness = roughness * read["metallic_roughness"][:, 1]
    roughness = np.clip(roughness, min_roughness, 1.0)

    normal = surface.normal
    if "normal" in read:
        n = (2.0 * read["normal"][:, :3] - 1.0) * np.array([material.normal_scale, material.normal_scale, 1.0])
        if surface.tangent is not None:
            tangent = _normalize(surface.tangent[:, :3])
            bitangent = surface.tangent[:, 3:4] * np.cross(normal, tangent)
        else:
            # No TANGENT: T along dP/du in the surface, B = N x T turned to point up the image
            # (-dP/dv), the frame MikkTSpace would give. Frames from screen derivatives (dP/du and
            # -dP/dv, or the UVs' surface gradients) are this one exactly where the UV axes are
            # orthogonal and equally scaled, as on the test's plane; elsewhere they differ.
            slot = slots["normal"]
            vertex_uvs = apply_uv_transform(slot.matrix(), primitive.uvs[slot.uv_set].astype(np.float64))
            dpdu, dpdv = (d[surface.triangle] for d in triangle_uv_derivatives(primitive, vertex_uvs))
            tangent = _normalize(dpdu - normal * _dot(normal, dpdu)[:, None])
            bitangent = np.cross(normal, tangent)
            bitangent *= np.where(_dot(bitangent, -dpdv) < 0, -1.0, 1.0)[:, None]
        normal = _normalize(tangent * n[:, :1] + bitangent * n[:, 1:2] + normal * n[:, 2:3])
    occlusion = np.ones(count)
    if "occlusion" in read:
        occlusion = 1.0 + material.occlusion_strength * (read["occlusion"][:, 0] - 1.0)
    emissive = np.broadcast_to(np.asarray(material.emissive, np.float64), (count, 3)) * material.emissive_strength
    if "emissive" in read:
        emissive = emissive * read["emissive"][:, :3]

    if material.unlit:
        color = base[:, :3]
    else:
        view = _normalize(eye - surface.position)
        color = lit_color(base[:, :3], metallic, roughness, normal, view, lights, occlusion, emissive)
    color = np.clip(color, 0.0, 1.0)

    # MASK's cutoff needs no label of its own: where it discards, another region shows.
    discarded = np.zeros(count, bool)
    alpha = np.ones(count)
    if material.alpha_mode == "MASK":
        discarded = base[:, 3] < material.alpha_cutoff
    elif material.alpha_mode == "BLEND":
        alpha = np.clip(base[:, 3], 0.0, 1.0)
    return Shaded(surface.pixels, color, alpha, discarded, nearest_texels, uv)


def lit_color(
    base: np.ndarray,
    metallic: np.ndarray,
    roughness: np.ndarray,
    normal: np.ndarray,
    view: np.ndarray,
    lights: np.ndarray,
    occlusion: np.ndarray | None = None,
    emissive: np.ndarray | None = None,
    visible: np.ndarray | None = None,
) -> np.ndarray:
    """The docs' lit colour (linear, not yet clamped) of K points: base K x 3, metallic and
    roughness K (roughness already clamped), unit normal and view K x 3, lights L x 3 unit
    directions; ``visible`` K x L (1 lit, 0 shadowed by the extrusion), default all lit."""
    count = len(normal)
    occlusion = np.ones(count) if occlusion is None else occlusion
    emissive = np.zeros((count, 3)) if emissive is None else emissive
    lights = np.asarray(lights, np.float64).reshape(-1, 3)
    visible = np.ones((count, len(lights))) if visible is None else visible
    a2 = (roughness**2) ** 2
    raw_n_dot_v = _dot(normal, view)
    n_dot_v = np.clip(raw_n_dot_v, MIN_NDOTV, 1.0)
    c_diff = base * (1.0 - metallic)[:, None]
    f0 = 0.04 * (1.0 - metallic)[:, None] + base * metallic[:, None]
    irradiance = KEY_IRRADIANCE / len(lights)
    color = np.zeros((count, 3))
    for number, light in enumerate(lights):
        n_dot_l = np.clip(normal @ light, 0.0, 1.0)
        half = _normalize(light + view)
        n_dot_h = np.clip(_dot(normal, half), 0.0, 1.0)
        v_dot_h = np.clip(_dot(view, half), 0.0, 1.0)
        fresnel = f0 + (1.0 - f0) * ((1.0 - v_dot_h) ** 5)[:, None]
        distribution = a2 / (math.pi * (n_dot_h**2 * (a2 - 1.0) + 1.0) ** 2)
        visibility = 1.0 / (
            (n_dot_l + np.sqrt(a2 + (1.0 - a2) * n_dot_l**2)) * (n_dot_v + np.sqrt(a2 + (1.0 - a2) * n_dot_v**2))
        )
        brdf = (1.0 - fresnel) * c_diff / math.pi + fresnel * (distribution * visibility)[:, None]
        color += visible[:, number : number + 1] * irradiance * n_dot_l[:, None] * brdf
    reflected = -view + 2.0 * raw_n_dot_v[:, None] * normal  # GLSL reflect(-V, N)
    env_a, env_b = env_brdf_approx(roughness, n_dot_v)
    ambient = c_diff * hemi(normal)[:, None] + hemi(reflected)[:, None] * (f0 * env_a[:, None] + env_b[:, None])
    return color + occlusion[:, None] * ambient + emissive


# --- Whole frames ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ReferenceImage:
    """The expected frame and where not to compare it."""

    image: np.ndarray  # H x W x 4 uint8, straight alpha, alpha 0 where nothing was drawn
    levels: np.ndarray  # H x W x 4 float: the same before rounding to 8 bits
    excluded: np.ndarray  # H x W bool: silhouettes, jumps by design, minified texture reads
    linear: np.ndarray  # H x W x 3: the nearest drawn layer's linear colour (0 where none)

    @property
    def covered(self) -> np.ndarray:
        return self.image[..., 3] > 0


def _changes_within(labels: np.ndarray, radius: int) -> np.ndarray:
    """Pixels that have a pixel with another label within ``radius`` (a square neighbourhood)."""
    height, width = labels.shape
    padded = np.pad(labels, radius, mode="edge")
    changed = np.zeros(labels.shape, bool)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            window = padded[radius + dy : radius + dy + height, radius + dx : radius + dx + width]
            changed |= window != labels
    return changed


def _texels_per_pixel(hits: Hits, uv: np.ndarray, pixels: np.ndarray, texture_size: tuple[int, int]) -> np.ndarray:
    """GL's isotropic LOD footprint (texels per pixel) of a read: the texel-space length of the
    UV step to the neighbouring pixels on the same primitive, the larger side per axis."""
    height, width = hits.hit.shape
    grid = np.full((height, width, 2), np.nan)
    grid.reshape(-1, 2)[pixels] = uv * np.asarray(texture_size, np.float64)
    footprint = np.zeros((height, width))
    for axis in (0, 1):
        step = np.linalg.norm(np.diff(grid, axis=axis), axis=-1)  # NaN where a side is not this primitive
        pad_before, pad_after = [(0, 0), (0, 0)], [(0, 0), (0, 0)]
        pad_before[axis], pad_after[axis] = (1, 0), (0, 1)
        backward = np.pad(step, pad_before, constant_values=np.nan)
        forward = np.pad(step, pad_after, constant_values=np.nan)
        footprint = np.fmax(footprint, np.fmax(backward, forward))
    return np.nan_to_num(footprint).reshape(-1)[pixels]


def render_reference(
    scene: PbrScene,
    camera: CameraParameters,
    lights: Sequence[Sequence[float]],
    size: tuple[int, int] = (128, 128),
    *,
    encode: Callable[[np.ndarray], np.ndarray] = srgb_encode,
    material_override: Callable[[Material], Material] | None = None,
    min_roughness: float = MIN_ROUGHNESS,
) -> ReferenceImage:
    """The frame the preview must draw of ``scene``: OPAQUE and MASK primitives depth-tested
    (MASK discarding below its cutoff), then BLEND primitives far to near by their bounds'
    centres, each blended over what is drawn in the sRGB-encoded colour (source-over, straight
    alpha out), behind nothing nearer.

    ``encode``, ``material_override`` and ``min_roughness`` make deliberately wrong references
    for the tests that show a comparison can fail."""
    width, height = size
    eye = np.asarray(camera.eye, np.float64)
    light_directions = _normalize(np.asarray(lights, np.float64).reshape(-1, 3))
    pixel_count = width * height

    layers = []  # (primitive, hits, shaded)
    for primitive in scene.primitives:
        if material_override is not None:
            primitive = replace(primitive, material=material_override(primitive.material))
        hits = cast(primitive, camera, size)
        shaded = shade(primitive, surface_at(primitive, hits), eye, light_directions, min_roughness=min_roughness)
        layers.append((primitive, hits, shaded))

    # Opaque pass: the nearest drawn (not discarded) OPAQUE or MASK fragment.
    depth = np.full(pixel_count, np.inf)
    owner = np.full(pixel_count, -1)
    for number, (primitive, hits, shaded) in enumerate(layers):
        if primitive.material.alpha_mode == "BLEND":
            continue
        drawn = shaded.pixels[~shaded.discarded]
        distance = hits.distance.reshape(-1)[drawn]
        nearer = distance < depth[drawn]
        depth[drawn[nearer]] = distance[nearer]
        owner[drawn[nearer]] = number

    levels = np.zeros((pixel_count, 4))
    linear = np.zeros((pixel_count, 3))
    front_distance = depth.copy()
    # Where each layer shows: its crease group and facing (-1 elsewhere), so that a change of
    # any of them, or of coverage, is a silhouette; and per nearest-filtered texture its texel.
    regions: list[np.ndarray] = []
    jumps: list[np.ndarray] = []
    minified = np.zeros(pixel_count, bool)

    def account(primitive: MeshPrimitive, hits: Hits, shaded: Shaded, shows: np.ndarray) -> None:
        """Record the labels and texture footprints of a layer where it shows (``shows``: of its hits)."""
        pixels = shaded.pixels[shows]
        region = np.full(pixel_count, -1, np.int64)
        triangle = hits.triangle.reshape(-1)[pixels]
        region[pixels] = primitive.groups[triangle] * 2 + hits.front.reshape(-1)[pixels]
        regions.append(region)
        for texels in shaded.nearest_texels.values():
            jump = np.full(pixel_count, -1, np.int64)
            jump[pixels] = texels[shows]
            jumps.append(jump)
        for name, slot in primitive.material.slots().items():
            texture_size = slot.texture.pixels.shape[1::-1]
            footprint = _texels_per_pixel(hits, shaded.uv[name], shaded.pixels, texture_size)
            minified[pixels] |= footprint[shows] > MAX_TEXELS_PER_PIXEL

    for number, (primitive, hits, shaded) in enumerate(layers):
        if primitive.material.alpha_mode == "BLEND":
            continue
        mine = owner[shaded.pixels] == number
        pixels = shaded.pixels[mine]
        levels[pixels, :3] = np.round(encode(shaded.color[mine]) * 255.0)
        levels[pixels, 3] = 255.0
        linear[pixels] = shaded.color[mine]
        account(primitive, hits, shaded, mine)

    blended = [number for number, (p, _, _) in enumerate(layers) if p.material.alpha_mode == "BLEND"]
    blended.sort(key=lambda n: -float(np.linalg.norm(layers[n][0].bounds_centre - eye)))
    for number in blended:
        primitive, hits, shaded = layers[number]
        visible = hits.distance.reshape(-1)[shaded.pixels] < depth[shaded.pixels]
        pixels = shaded.pixels[visible]
        source = encode(shaded.color[visible])
        source_alpha = shaded.alpha[visible][:, None]
        below = levels[pixels] / 255.0
        out_alpha = source_alpha + below[:, 3:4] * (1.0 - source_alpha)
        premultiplied = source * source_alpha + below[:, :3] * below[:, 3:4] * (1.0 - source_alpha)
        straight = np.where(out_alpha > 0, premultiplied / np.maximum(out_alpha, 1e-12), 0.0)
        levels[pixels, :3] = np.round(straight * 255.0)
        levels[pixels, 3] = np.round(out_alpha[:, 0] * 255.0)
        nearer = hits.distance.reshape(-1)[pixels] < front_distance[pixels]
        linear[pixels[nearer]] = shaded.color[visible][nearer]
        front_distance[pixels[nearer]] = hits.distance.reshape(-1)[pixels[nearer]]
        account(primitive, hits, shaded, visible)

    shape = (height, width)
    excluded = minified.reshape(shape)
    for region in regions:
        excluded |= _changes_within(region.reshape(shape), SILHOUETTE_MARGIN)
    for jump in jumps:
        excluded |= _changes_within(jump.reshape(shape), JUMP_MARGIN)
    image = np.clip(levels, 0, 255).astype(np.uint8).reshape(height, width, 4)
    return ReferenceImage(image, levels.reshape(height, width, 4), excluded, linear.reshape(height, width, 3))


# --- Comparison -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Agreement:
    """How far a render is from the reference, in 8-bit levels, over the compared pixels."""

    mean_abs_error: float  # over the colour channels of pixels the reference covers
    max_abs_error: float  # over colour (covered pixels) and alpha (every compared pixel)
    compared_pixels: int
    covered_pixels: int  # compared pixels the reference covers
    error: np.ndarray  # H x W, the larger per-pixel channel error (0 where not compared)

    def within(self, mean_levels: float = 1.0, max_levels: float = 4.0) -> bool:
        return self.mean_abs_error <= mean_levels and self.max_abs_error <= max_levels

    def describe(self) -> str:
        return (
            f"MAE {self.mean_abs_error:.3f}/255, max {self.max_abs_error:.0f}/255 over "
            f"{self.covered_pixels} covered of {self.compared_pixels} compared pixels"
        )


def agreement(actual: np.ndarray, reference: ReferenceImage) -> Agreement:
    """Compare an H x W x 4 uint8 render with the reference away from excluded pixels: colour
    where the reference drew something, coverage (alpha) everywhere compared."""
    compared = ~reference.excluded
    covered = compared & reference.covered
    difference = np.abs(actual.astype(np.float64) - reference.image.astype(np.float64))
    colour = difference[..., :3].max(axis=-1)
    error = np.where(covered, np.maximum(colour, difference[..., 3]), np.where(compared, difference[..., 3], 0.0))
    mean = float(difference[covered][:, :3].mean()) if covered.any() else 0.0
    return Agreement(mean, float(error.max()), int(compared.sum()), int(covered.sum()), error)
