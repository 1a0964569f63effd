"""Procedural stand-ins for the public sample assets a new user tries first, written as glTF by
hand (pygltflib), so the preview is tested on what real assets carry:

- :func:`textured_box`: Khronos' textured and normal-mapped boxes: every texture slot (base
  colour, metallic-roughness, normal with TANGENT, occlusion, emissive) with mipmapped samplers;
- :func:`skinned_mesh`: CesiumMan's skinned limb: JOINTS_0/WEIGHTS_0, a skin with inverse bind
  matrices, an animation that bends it, a base colour texture;
- :func:`truck_like`: Cesium's milk truck: node hierarchies with a mirrored (negative scale)
  node, painted metal, rubber, BLEND glass, a MASK grille whose texture sits on TEXCOORD_1 under
  ``KHR_texture_transform``, ``KHR_materials_unlit`` lamps and a ``COLOR_0`` stripe;
- :func:`curved_unwrapped`: a helmet-stand-like revolved surface unwrapped by extrutool.

Every builder writes one deterministic .glb and returns its path. What a test needs in order to
check a render against facts (where a checker cell lies on a face, the texture transform, the
grille's alpha pattern, the truck's parts) is exported here, and the builders use the same
values, so asset and test cannot drift apart.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from pathlib import Path

import numpy as np
import pygltflib

from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER, LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT
from extrutool.gltf.document import Document, empty_document

TEXTURE_TRANSFORM = "KHR_texture_transform"
MATERIALS_UNLIT = "KHR_materials_unlit"

# --- Geometry shared by the builders --------------------------------------------------------

#: A box's faces as (outward normal, the direction u runs, the direction v runs), so that each
#: face shows its texture upright from outside: v runs down the four sides (glTF's UV origin is
#: the image's top-left corner), and towards the front (+Z) on top.
BOX_FACES: tuple[tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]], ...] = (
    ((0, 0, 1), (1, 0, 0), (0, -1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, -1, 0)),
    ((1, 0, 0), (0, 0, -1), (0, -1, 0)),
    ((-1, 0, 0), (0, 0, 1), (0, -1, 0)),
    ((0, 1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, -1)),
)
_QUAD_UVS = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))


def box_face_point(
    face: int, u: float, v: float, centre: np.ndarray | tuple = (0.0, 0.0, 0.0), extents=(1.0, 1.0, 1.0)
) -> np.ndarray:
    """The point of face ``face`` (an index into :data:`BOX_FACES`) at texture coordinates (u, v)."""
    normal, right, down = (np.asarray(axis, np.float64) for axis in BOX_FACES[face])
    local = 0.5 * normal + (u - 0.5) * right + (v - 0.5) * down
    return np.asarray(centre, np.float64) + local * np.asarray(extents, np.float64)


def _box_arrays(centre=(0.0, 0.0, 0.0), extents=(1.0, 1.0, 1.0)) -> dict[str, np.ndarray]:
    """24 vertices (each face its own), flat normals, per-face unit UVs and glTF tangents.

    The tangent is the direction u runs; ``w = +1`` because ``cross(N, T)`` is the face's "up",
    the direction in which v decreases, which is where glTF's normal maps point their green
    channel (image up)."""
    positions, normals, uvs, tangents, faces = [], [], [], [], []
    for face, (normal, right, _down) in enumerate(BOX_FACES):
        base = len(positions)
        for u, v in _QUAD_UVS:
            positions.append(box_face_point(face, u, v, centre, extents))
            normals.append(normal)
            uvs.append((u, v))
            tangents.append((*right, 1.0))
        # (u, v) -> right, down: counter-clockwise seen from outside is 0, 2, 1 (cross(right,
        # down) points inwards).
        faces += [(base, base + 2, base + 1), (base, base + 3, base + 2)]
    return {
        "positions": np.array(positions, np.float32),
        "normals": np.array(normals, np.float32),
        "uvs": np.array(uvs, np.float32),
        "tangents": np.array(tangents, np.float32),
        "faces": np.array(faces, np.int64),
    }


def _revolved(runs: list[list[tuple[float, float]]], sections: int) -> dict[str, np.ndarray]:
    """A surface of revolution about +Y from a profile of (radius, height) points.

    Each run is smooth (its points share normals with their neighbours); a crease between runs
    gets its own vertices. u = angle / 2 pi (the seam's vertices are doubled, u = 0 and 1), v =
    arc length along the whole profile, 0 to 1. Triangles that collapse onto the axis are left
    out, and every triangle faces away from the profile's inside."""
    lengths = [np.linalg.norm(np.diff(np.asarray(run, np.float64), axis=0), axis=1) for run in runs]
    total = float(sum(segment.sum() for segment in lengths))
    angles = np.linspace(0.0, 2.0 * math.pi, sections + 1)
    positions, normals, uvs, faces = [], [], [], []
    travelled = 0.0
    for run, segment in zip(runs, lengths, strict=True):
        points = np.asarray(run, np.float64)
        along = np.gradient(points, axis=0) if len(points) > 2 else np.repeat(points[1:] - points[:1], 2, axis=0)
        profile_normals = np.column_stack([along[:, 1], -along[:, 0]])  # the outward side of the profile
        profile_normals /= np.linalg.norm(profile_normals, axis=1, keepdims=True)
        arc = travelled + np.concatenate([[0.0], np.cumsum(segment)])
        travelled = float(arc[-1])
        base = len(positions)
        for (radius, height), (n_r, n_y), v in zip(points, profile_normals, arc / total, strict=True):
            for angle in angles:
                s, c = math.sin(angle), math.cos(angle)
                positions.append((radius * s, height, radius * c))
                normals.append((n_r * s, n_y, n_r * c))
                uvs.append((angle / (2.0 * math.pi), v))
        columns = sections + 1
        for i in range(len(points) - 1):
            for k in range(sections):
                a, b = base + i * columns + k, base + i * columns + k + 1
                c, d = base + (i + 1) * columns + k + 1, base + (i + 1) * columns + k
                faces += [(a, b, c), (a, c, d)]
    positions_array = np.array(positions, np.float64)
    normals_array = np.array(normals, np.float64)
    triangles = np.array(faces, np.int64)
    corners = positions_array[triangles]
    crossed = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    triangles = triangles[np.linalg.norm(crossed, axis=1) > 1e-12]
    crossed = crossed[np.linalg.norm(crossed, axis=1) > 1e-12]
    inward = np.einsum("ij,ij->i", crossed, normals_array[triangles].sum(axis=1)) < 0
    triangles[inward] = triangles[inward][:, ::-1]
    return {
        "positions": positions_array.astype(np.float32),
        "normals": normals_array.astype(np.float32),
        "uvs": np.array(uvs, np.float32),
        "faces": triangles,
    }


def _primitive(
    document: Document, arrays: dict[str, np.ndarray], material: int | None, keep: Collection[str] | None = None
) -> pygltflib.Primitive:
    """One indexed triangle primitive from named arrays: positions, faces, and any of normals,
    uvs (TEXCOORD_0), uvs1 (TEXCOORD_1), tangents, colors (RGBA uint8), joints, weights;
    ``keep`` names the optional ones written (default: all there are)."""
    if keep is not None:
        arrays = {name: value for name, value in arrays.items() if name in {"positions", "faces", *keep}}
    attributes = pygltflib.Attributes(POSITION=document.add_accessor(arrays["positions"], bounds=True))
    if "normals" in arrays:
        attributes.NORMAL = document.add_accessor(arrays["normals"].astype(np.float32))
    if "tangents" in arrays:
        attributes.TANGENT = document.add_accessor(arrays["tangents"].astype(np.float32))
    if "uvs" in arrays:
        attributes.TEXCOORD_0 = document.add_accessor(arrays["uvs"].astype(np.float32))
    if "uvs1" in arrays:
        attributes.TEXCOORD_1 = document.add_accessor(arrays["uvs1"].astype(np.float32))
    if "colors" in arrays:
        attributes.COLOR_0 = document.add_accessor(arrays["colors"].astype(np.uint8), normalized=True)
    if "joints" in arrays:
        attributes.JOINTS_0 = document.add_accessor(arrays["joints"].astype(np.uint8))
    if "weights" in arrays:
        attributes.WEIGHTS_0 = document.add_accessor(arrays["weights"].astype(np.float32))
    indices = document.add_accessor(arrays["faces"].reshape(-1).astype(np.uint16), target=ELEMENT_ARRAY_BUFFER)
    return pygltflib.Primitive(attributes=attributes, indices=indices, material=material)


def _mesh(document: Document, name: str, primitives: list[pygltflib.Primitive]) -> int:
    document.gltf.meshes.append(pygltflib.Mesh(name=name, primitives=primitives))
    return len(document.gltf.meshes) - 1


def _node(document: Document, name: str, **fields) -> int:
    document.gltf.nodes.append(pygltflib.Node(name=name, **fields))
    return len(document.gltf.nodes) - 1


def _mipmapped_sampler(document: Document) -> int:
    document.gltf.samplers.append(
        pygltflib.Sampler(magFilter=LINEAR, minFilter=LINEAR_MIPMAP_LINEAR, wrapS=REPEAT, wrapT=REPEAT)
    )
    return len(document.gltf.samplers) - 1


def _texture(document: Document, pixels: np.ndarray, name: str, sampler: int) -> int:
    image = document.add_png(np.ascontiguousarray(pixels, np.uint8), name)
    document.gltf.textures.append(pygltflib.Texture(source=image, sampler=sampler, name=name))
    return len(document.gltf.textures) - 1


def _material(document: Document, **fields) -> int:
    document.gltf.materials.append(pygltflib.Material(**fields))
    return len(document.gltf.materials) - 1


def _pbr(base_color=(1.0, 1.0, 1.0, 1.0), metallic=1.0, roughness=1.0, texture=None) -> pygltflib.PbrMetallicRoughness:
    return pygltflib.PbrMetallicRoughness(
        baseColorFactor=list(base_color), metallicFactor=metallic, roughnessFactor=roughness, baseColorTexture=texture
    )


def srgb_encode(linear: np.ndarray | tuple) -> np.ndarray:
    """The exact piecewise sRGB curve, linear [0, 1] to encoded [0, 1]."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


# --- The textured box -------------------------------------------------------------------------

#: The box's texture slots, named as glTF's material properties are in extrutool.
BOX_SLOTS = ("base_color", "metallic_roughness", "normal", "occlusion", "emissive")
BOX_TEXTURE_SIZE = 64
BOX_CELLS = 4  # checker cells per side: 16 texels each
CHECKER_RED = (196, 40, 36)  # sRGB
CHECKER_GREEN = (44, 150, 64)  # sRGB
BOX_EMISSIVE_FACTOR = (1.0, 0.6, 0.15)
#: Texels (rows, columns) each altered copy of the box changes in its one texture.
ALTERED_PATCH = (slice(40, 56), slice(8, 24))
_GROOVE_HALF_WIDTH = 2.0  # texels either side of a cell border
_LOGO_RING = (9.0, 13.0)  # inner and outer radius in texels, round the texture's centre
_LOGO_DOT = 4.0  # radius of the emissive dot in the logo's centre


def checker_cell_is_red(row: int, column: int) -> bool:
    """Whether checker cell (row, column) of the box's base colour is red (else green)."""
    return (row + column) % 2 == 0


def checker_cell_uv(row: int, column: int) -> tuple[float, float]:
    """The UV of a checker cell's centre."""
    return ((column + 0.5) / BOX_CELLS, (row + 0.5) / BOX_CELLS)


#: Checker cells the logo, the grooves and the emissive dot leave alone: the border ring.
PLAIN_CHECKER_CELLS = tuple(
    (row, column) for row in range(BOX_CELLS) for column in range(BOX_CELLS) if row in (0, 3) or column in (0, 3)
)


def _texel_grid(size: int) -> tuple[np.ndarray, np.ndarray]:
    rows, columns = np.mgrid[0:size, 0:size].astype(np.float64) + 0.5
    return rows, columns


def _groove_offsets(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Each texel's signed distance (texels) to the nearest cell border, across columns and rows."""
    rows, columns = _texel_grid(size)
    cell = size / BOX_CELLS
    return columns - np.round(columns / cell) * cell, rows - np.round(rows / cell) * cell


def _logo_radius(size: int) -> np.ndarray:
    rows, columns = _texel_grid(size)
    return np.hypot(rows - size / 2, columns - size / 2)


def box_textures() -> dict[str, np.ndarray]:
    """The box's five textures by slot (RGBA uint8, :data:`BOX_TEXTURE_SIZE` square): a red and
    green checker with grooves between the cells and a logo (a white ring round a blue disc with
    a glowing dot), as a painted, bevelled crate would have."""
    size = BOX_TEXTURE_SIZE
    rows, columns = _texel_grid(size)
    cell = size // BOX_CELLS
    red = ((rows // cell + columns // cell) % 2 == 0)[..., None]
    radius = _logo_radius(size)
    ring = ((radius >= _LOGO_RING[0]) & (radius < _LOGO_RING[1]))[..., None]
    disc = (radius < _LOGO_RING[0])[..., None]
    dot = (radius < _LOGO_DOT)[..., None]
    across, down = _groove_offsets(size)
    in_groove_x, in_groove_y = np.abs(across) < _GROOVE_HALF_WIDTH, np.abs(down) < _GROOVE_HALF_WIDTH
    groove = (in_groove_x | in_groove_y)[..., None]
    opaque = np.full((size, size, 1), 255.0)

    base = np.where(red, CHECKER_RED, CHECKER_GREEN).astype(np.float64)
    base = np.where(ring, (240, 238, 230), np.where(disc, (30, 52, 140), base))
    base = np.where(groove & ~(ring | disc), base * 0.55, base)

    # Linear data: G roughness, B metalness (R unused, left white as packed ORM maps do).
    roughness = np.where(ring, 0.3, np.where(groove, 0.85, 0.6))
    metalness = np.where(ring, 1.0, 0.0)
    metallic_roughness = np.concatenate([np.ones_like(roughness), roughness, metalness], axis=-1) * 255.0

    # Bevelled cell edges: each cell's surface tilts down into the groove at its borders. In the
    # normal map +x is +u and +y is image up, so a texel below a border (down > 0) tilts up.
    tilt = math.sin(math.radians(30))
    n_x = np.where(in_groove_x, -np.sign(across) * tilt, 0.0)
    n_y = np.where(in_groove_y, np.sign(down) * tilt, 0.0)
    n_z = np.sqrt(np.clip(1.0 - n_x**2 - n_y**2, 0.0, 1.0))
    normal = (np.stack([n_x, n_y, n_z], axis=-1) * 0.5 + 0.5) * 255.0

    occlusion = np.repeat(np.where(groove, 0.45, 1.0), 3, axis=-1) * 255.0
    emissive = np.where(dot, (255.0, 255.0, 255.0), (0.0, 0.0, 0.0))

    textures = {
        "base_color": base,
        "metallic_roughness": metallic_roughness,
        "normal": normal,
        "occlusion": occlusion,
        "emissive": emissive,
    }
    return {slot: np.concatenate([rgb, opaque], axis=-1).round().astype(np.uint8) for slot, rgb in textures.items()}


def altered_box_texture(slot: str, pixels: np.ndarray) -> np.ndarray:
    """``pixels`` (the box's ``slot`` texture) with the :data:`ALTERED_PATCH` changed slightly
    but visibly, the way an artist's edit would: a colour shift, a polished metal patch, a
    dent, a dirt stain, a glowing panel."""
    altered = pixels.copy()
    patch = altered[ALTERED_PATCH]
    if slot == "base_color":
        patch[..., :3] = np.clip(patch[..., :3] * (0.6, 0.6, 1.0) + (0, 0, 120), 0, 255).astype(np.uint8)
    elif slot == "metallic_roughness":
        patch[..., 1], patch[..., 2] = 50, 255  # smooth metal
    elif slot == "normal":
        tilt = math.radians(35)
        patch[..., :3] = np.round((np.array([math.sin(tilt), 0.0, math.cos(tilt)]) * 0.5 + 0.5) * 255)
    elif slot == "occlusion":
        patch[..., :3] = 0  # fully occluded
    elif slot == "emissive":
        patch[..., :3] = 200
    else:
        raise ValueError(f"no texture slot {slot!r}; the box's are {', '.join(BOX_SLOTS)}")
    return altered


def textured_box(path: Path, *, altered_slot: str | None = None) -> Path:
    """A unit cube (24 vertices, each face the whole texture) with all five texture slots, each
    its own image, mipmapped; ``altered_slot`` changes that one texture (:func:`altered_box_texture`)."""
    document = empty_document(path)
    gltf = document.gltf
    sampler = _mipmapped_sampler(document)
    pixels = box_textures()
    if altered_slot is not None:
        pixels[altered_slot] = altered_box_texture(altered_slot, pixels[altered_slot])
    textures = {slot: _texture(document, pixels[slot], slot.replace("_", " "), sampler) for slot in BOX_SLOTS}
    pbr = _pbr(texture=pygltflib.TextureInfo(index=textures["base_color"]))
    pbr.metallicRoughnessTexture = pygltflib.TextureInfo(index=textures["metallic_roughness"])
    material = _material(
        document,
        name="crate",
        pbrMetallicRoughness=pbr,
        normalTexture=pygltflib.NormalMaterialTexture(index=textures["normal"], scale=1.0),
        occlusionTexture=pygltflib.OcclusionTextureInfo(index=textures["occlusion"], strength=1.0),
        emissiveTexture=pygltflib.TextureInfo(index=textures["emissive"]),
        emissiveFactor=list(BOX_EMISSIVE_FACTOR),
    )
    mesh = _mesh(document, "box", [_primitive(document, _box_arrays(), material)])
    gltf.scenes[0].nodes.append(_node(document, "textured box", mesh=mesh))
    document.save(path)
    return path


# --- The skinned limb -------------------------------------------------------------------------

LIMB_RADIUS = 0.12
LIMB_LENGTH = 1.0
ELBOW_HEIGHT = 0.5  # where the second joint sits
LIMB_SECTIONS = 16
#: The animation's keys: the elbow bent round Z by these angles (degrees) at 0 s and 1 s. Neither
#: is the bind pose, so a preview that played the animation would show a bent limb.
ELBOW_KEYS_DEG = (20.0, 80.0)


def limb_arrays() -> dict[str, np.ndarray]:
    """The limb's bind-pose geometry: a capped cylinder along +Y, 10 segments, weighted from the
    shoulder joint at the bottom to the elbow joint over its middle fifth."""
    heights = np.linspace(0.0, LIMB_LENGTH, 11)
    runs = [
        [(0.0, 0.0), (LIMB_RADIUS, 0.0)],
        [(LIMB_RADIUS, float(y)) for y in heights],
        [(LIMB_RADIUS, LIMB_LENGTH), (0.0, LIMB_LENGTH)],
    ]
    arrays = _revolved(runs, LIMB_SECTIONS)
    y = arrays["positions"][:, 1].astype(np.float64)
    ramp = np.clip((y - (ELBOW_HEIGHT - 0.1)) / 0.2, 0.0, 1.0)
    elbow = ramp * ramp * (3 - 2 * ramp)
    arrays["weights"] = np.column_stack([1.0 - elbow, elbow, np.zeros_like(y), np.zeros_like(y)]).astype(np.float32)
    # A joint listed with no weight is flagged by the validator: those slots name joint 0.
    arrays["joints"] = np.column_stack([np.zeros_like(y), elbow > 0, np.zeros_like(y), np.zeros_like(y)])
    return arrays


def limb_texture() -> np.ndarray:
    """A sleeve: bands round the limb (v runs along it) and a seam line down one side (u)."""
    size = 64
    rows, columns = _texel_grid(size)
    band = (rows // 8) % 2 == 0
    rgb = np.where(band[..., None], (214, 170, 132), (44, 62, 118)).astype(np.float64)
    seam = np.abs(columns - size / 4) < 2
    rgb = np.where(seam[..., None], (236, 200, 60), rgb)
    return np.concatenate([rgb, np.full((size, size, 1), 255.0)], axis=-1).astype(np.uint8)


def _quaternion_z(degrees: float) -> list[float]:
    half = math.radians(degrees) / 2
    return [0.0, 0.0, math.sin(half), math.cos(half)]


def skinned_mesh(path: Path) -> Path:
    """A rigged limb: two joints (shoulder at the origin, elbow at :data:`ELBOW_HEIGHT`), a skin
    whose inverse bind matrices undo the joints' rest transforms (so the rest pose is the bind
    pose), an animation bending the elbow, and a textured material."""
    document = empty_document(path)
    gltf = document.gltf
    sampler = _mipmapped_sampler(document)
    texture = _texture(document, limb_texture(), "sleeve", sampler)
    material = _material(
        document,
        name="sleeve",
        pbrMetallicRoughness=_pbr(metallic=0.0, roughness=0.7, texture=pygltflib.TextureInfo(index=texture)),
    )
    mesh = _mesh(document, "limb", [_primitive(document, limb_arrays(), material)])
    elbow = _node(document, "elbow", translation=[0.0, ELBOW_HEIGHT, 0.0])
    shoulder = _node(document, "shoulder", children=[elbow])
    # Column-major, as glTF stores matrices: the elbow's inverse bind matrix moves it back down.
    inverse_binds = np.stack([np.eye(4), np.eye(4)])
    inverse_binds[1, :3, 3] = [0.0, -ELBOW_HEIGHT, 0.0]
    binds = document.add_accessor(
        np.ascontiguousarray(inverse_binds.transpose(0, 2, 1).reshape(2, 16), np.float32), target=None, kind="MAT4"
    )
    gltf.skins.append(
        pygltflib.Skin(name="arm", joints=[shoulder, elbow], skeleton=shoulder, inverseBindMatrices=binds)
    )
    limb = _node(document, "limb", mesh=mesh, skin=0)
    gltf.scenes[0].nodes += [limb, shoulder]
    times = document.add_accessor(np.array([0.0, 1.0], np.float32), target=None, bounds=True)
    rotations = document.add_accessor(
        np.array([_quaternion_z(angle) for angle in ELBOW_KEYS_DEG], np.float32), target=None
    )
    gltf.animations.append(
        pygltflib.Animation(
            name="bend",
            samplers=[pygltflib.AnimationSampler(input=times, output=rotations, interpolation="LINEAR")],
            channels=[
                pygltflib.AnimationChannel(
                    sampler=0, target=pygltflib.AnimationChannelTarget(node=elbow, path="rotation")
                )
            ],
        )
    )
    document.save(path)
    return path


# --- The truck --------------------------------------------------------------------------------

#: The truck's top-level parts, which :func:`truck_like` can leave out for comparisons.
TRUCK_PARTS = ("body", "cab", "glass", "grille", "lamps", "stripe", "wheels")
BODY_CENTRE, BODY_EXTENTS = (0.0, 0.55, -0.325), (1.0, 0.7, 1.55)
CAB_CENTRE, CAB_EXTENTS = (0.0, 0.6, 0.8), (1.0, 0.8, 0.6)
CAB_FRONT_Z = CAB_CENTRE[2] + CAB_EXTENTS[2] / 2
DECAL_Z = CAB_FRONT_Z + 0.004  # windscreen, grille and lamps stand just proud of the cab
#: Front-facing rectangles on the cab's front, (x0, x1, y0, y1).
WINDSCREEN = (-0.44, 0.44, 0.62, 0.95)
GRILLE = (-0.28, 0.28, 0.27, 0.53)
LAMPS = ((-0.46, -0.33, 0.32, 0.46), (0.33, 0.46, 0.32, 0.46))
#: The stripe along the body's right (+X) side: z from back to front, y from bottom to top.
STRIPE_X = BODY_CENTRE[0] + BODY_EXTENTS[0] / 2 + 0.004
STRIPE_Z, STRIPE_Y = (-1.0, 0.35), (0.45, 0.6)
STRIPE_FRONT_COLOR, STRIPE_BACK_COLOR = (255, 200, 0, 255), (30, 80, 255, 255)

PAINT = (0.62, 0.06, 0.04, 1.0)
GLASS = (0.55, 0.7, 0.8, 0.35)
LAMP = (1.0, 0.85, 0.4, 1.0)
GRILLE_ALPHA_CUTOFF = 0.4
#: The grille texture's KHR_texture_transform: with this rotation the texture's horizontal
#: slots become upright bars across the grille, SCALE[0] of them.
GRILLE_OFFSET = (0.0, 0.1)
GRILLE_ROTATION = math.pi / 2
GRILLE_SCALE = (4.0, 1.0)
GRILLE_TEXTURE_SIZE = 32

WHEEL_RADIUS, WHEEL_HALF_WIDTH, HUB_OUTSET = 0.22, 0.08, 0.086
AXLE_X, AXLE_Y, AXLE_Z = -0.58, 0.22, (0.75, -0.7)  # the left side; the right is its mirror image


def grille_alpha(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The grille texture's alpha (0 or 1) at texture coordinates (after the transform): solid in
    the top half of each repeat, a slot in the bottom half (wrap REPEAT)."""
    _, v = np.broadcast_arrays(np.asarray(u, np.float64), np.asarray(v, np.float64))
    return (np.mod(v, 1.0) < 0.5).astype(np.float64)


def grille_texture() -> np.ndarray:
    size = GRILLE_TEXTURE_SIZE
    rows, columns = _texel_grid(size)
    alpha = grille_alpha(columns / size, rows / size)
    # Chrome bars with a brighter line along each bar's middle, as a pressed grille catches light.
    shade = 170 + 60 * np.cos(np.pi * (np.mod(rows / size, 0.5) - 0.25) / 0.5)
    rgb = np.repeat(shade[..., None], 3, axis=-1)
    return np.concatenate([rgb, alpha[..., None] * 255.0], axis=-1).round().astype(np.uint8)


def texture_transform(
    uv: np.ndarray,
    offset: tuple[float, float] = GRILLE_OFFSET,
    rotation: float = GRILLE_ROTATION,
    scale: tuple[float, float] = GRILLE_SCALE,
) -> np.ndarray:
    """KHR_texture_transform's ``T(offset) R(rotation) S(scale) (u, v, 1)`` on (N, 2) UVs.

    R is the rotation the extension's example, its sample model (TextureTransformTest) and the
    viewers that pass it use: ``u' = cos u + sin v, v' = -sin u + cos v`` (counter-clockwise in
    glTF's v-down UV space; the README's GLSL listing, read column-major, is the transpose:
    KhronosGroup/glTF issue 1563)."""
    scaled = np.asarray(uv, np.float64) * scale
    c, s = math.cos(rotation), math.sin(rotation)
    return np.column_stack([c * scaled[:, 0] + s * scaled[:, 1], -s * scaled[:, 0] + c * scaled[:, 1]]) + offset


def grille_uv1(points: np.ndarray) -> np.ndarray:
    """The grille's TEXCOORD_1 at world points on it: u across (x), v down (y)."""
    x0, x1, y0, y1 = GRILLE
    points = np.asarray(points, np.float64)
    return np.column_stack([(points[:, 0] - x0) / (x1 - x0), (y1 - points[:, 1]) / (y1 - y0)])


def front_rectangle_point(rectangle: tuple[float, float, float, float], s: float, t: float) -> np.ndarray:
    """The point of a rectangle on the cab's front at fractions (s across, t up) of it."""
    x0, x1, y0, y1 = rectangle
    return np.array([x0 + s * (x1 - x0), y0 + t * (y1 - y0), DECAL_Z])


def stripe_point(s: float, t: float) -> np.ndarray:
    """The stripe's point at fractions s from its back end to its front, t up."""
    return np.array(
        [STRIPE_X, STRIPE_Y[0] + t * (STRIPE_Y[1] - STRIPE_Y[0]), STRIPE_Z[0] + s * (STRIPE_Z[1] - STRIPE_Z[0])]
    )


def _front_quads(rectangles) -> dict[str, np.ndarray]:
    """Quads facing +Z at :data:`DECAL_Z`, UVs across and down each one."""
    positions, uvs, faces = [], [], []
    for x0, x1, y0, y1 in rectangles:
        base = len(positions)
        positions += [(x0, y1, DECAL_Z), (x1, y1, DECAL_Z), (x1, y0, DECAL_Z), (x0, y0, DECAL_Z)]
        uvs += list(_QUAD_UVS)
        faces += [(base, base + 2, base + 1), (base, base + 3, base + 2)]
    positions_array = np.array(positions, np.float32)
    return {
        "positions": positions_array,
        "normals": np.tile(np.float32([0, 0, 1]), (len(positions_array), 1)),
        "uvs": np.array(uvs, np.float32),
        "faces": np.array(faces, np.int64),
    }


def _stripe_arrays() -> dict[str, np.ndarray]:
    (z0, z1), (y0, y1) = STRIPE_Z, STRIPE_Y
    positions = np.array([(STRIPE_X, y1, z1), (STRIPE_X, y1, z0), (STRIPE_X, y0, z0), (STRIPE_X, y0, z1)], np.float32)
    colors = np.array([STRIPE_FRONT_COLOR, STRIPE_BACK_COLOR, STRIPE_BACK_COLOR, STRIPE_FRONT_COLOR], np.uint8)
    return {
        "positions": positions,
        "normals": np.tile(np.float32([1, 0, 0]), (4, 1)),
        "colors": colors,
        "faces": np.array([(0, 2, 1), (0, 3, 2)], np.int64),
    }


def truck_like(path: Path, *, omit: Collection[str] = (), grille_offset: tuple[float, float] = GRILLE_OFFSET) -> Path:
    """A milk-truck-like vehicle: a cargo body and a cab in painted metal, a BLEND windscreen, a
    MASK grille (its texture on TEXCOORD_1 under KHR_texture_transform; TEXCOORD_0 holds other,
    swapped UVs a reader must not use), unlit lamps, a vertex-coloured stripe, and four rubber
    wheels with chrome hubs: the left pair under an axle node, the right pair the same nodes
    under a node mirrored by scale (-1, 1, 1), hubs outwards on both sides.

    ``omit`` leaves out parts (names in :data:`TRUCK_PARTS`); ``grille_offset`` moves the
    grille's texture."""
    unknown = set(omit) - set(TRUCK_PARTS)
    if unknown:
        raise ValueError(f"no truck part(s) {sorted(unknown)}; the parts are {', '.join(TRUCK_PARTS)}")
    document = empty_document(path)
    gltf = document.gltf
    document.use_extension(TEXTURE_TRANSFORM)
    document.use_extension(MATERIALS_UNLIT)
    sampler = _mipmapped_sampler(document)
    grille_image = _texture(document, grille_texture(), "grille", sampler)
    paint = _material(document, name="painted metal", pbrMetallicRoughness=_pbr(PAINT, 1.0, 0.3))
    rubber = _material(document, name="rubber", pbrMetallicRoughness=_pbr((0.04, 0.04, 0.04, 1.0), 0.0, 0.9))
    chrome = _material(document, name="chrome", pbrMetallicRoughness=_pbr((0.9, 0.9, 0.92, 1.0), 1.0, 0.2))
    glass = _material(document, name="glass", pbrMetallicRoughness=_pbr(GLASS, 0.0, 0.05), alphaMode="BLEND")
    transform = {"offset": list(grille_offset), "rotation": GRILLE_ROTATION, "scale": list(GRILLE_SCALE)}
    grille_info = pygltflib.TextureInfo(index=grille_image, texCoord=1, extensions={TEXTURE_TRANSFORM: transform})
    grille = _material(
        document,
        name="grille",
        pbrMetallicRoughness=_pbr((1.0, 1.0, 1.0, 1.0), 1.0, 0.35, texture=grille_info),
        alphaMode="MASK",
        alphaCutoff=GRILLE_ALPHA_CUTOFF,
    )
    lamp = _material(
        document,
        name="lamp",
        pbrMetallicRoughness=_pbr(LAMP, 0.0, 0.9),  # what viewers without the extension show
        extensions={MATERIALS_UNLIT: {}},
    )
    stripe = _material(document, name="stripe", pbrMetallicRoughness=_pbr((1.0, 1.0, 1.0, 1.0), 0.0, 0.5))

    parts: dict[str, Callable[[], int]] = {}

    def single(name: str, arrays: dict[str, np.ndarray], material: int, keep=("normals",)) -> Callable[[], int]:
        return lambda: _node(document, name, mesh=_mesh(document, name, [_primitive(document, arrays, material, keep)]))

    parts["body"] = single("body", _box_arrays(BODY_CENTRE, BODY_EXTENTS), paint)
    parts["cab"] = single("cab", _box_arrays(CAB_CENTRE, CAB_EXTENTS), paint)
    parts["glass"] = single("windscreen", _front_quads([WINDSCREEN]), glass)
    grille_arrays = _front_quads([GRILLE])
    grille_arrays["uvs1"] = grille_uv1(grille_arrays["positions"]).astype(np.float32)
    grille_arrays["uvs"] = grille_arrays["uvs1"][:, ::-1].copy()
    parts["grille"] = single("grille", grille_arrays, grille, keep=("normals", "uvs", "uvs1"))
    parts["lamps"] = single("lamps", _front_quads(LAMPS), lamp)
    parts["stripe"] = single("stripe", _stripe_arrays(), stripe, keep=("normals", "colors"))

    def wheels() -> int:
        profile = [
            (0.2, -WHEEL_HALF_WIDTH),
            (0.215, -0.06),
            (WHEEL_RADIUS, 0.0),
            (0.215, 0.06),
            (0.2, WHEEL_HALF_WIDTH),
        ]
        tyre = _revolved([[(0.0, -WHEEL_HALF_WIDTH), profile[0]], profile, [profile[-1], (0.0, WHEEL_HALF_WIDTH)]], 24)
        # The hub on the wheel's local -Y side, which the wheel nodes turn outwards (-X on the left).
        hub = _revolved([[(0.0, -HUB_OUTSET), (0.13, -HUB_OUTSET)], [(0.13, -HUB_OUTSET), (0.13, -0.07)]], 24)
        wheel = _mesh(
            document,
            "wheel",
            [_primitive(document, tyre, rubber, ("normals",)), _primitive(document, hub, chrome, ("normals",))],
        )
        local_y_to_x = _quaternion_z(-90.0)

        def axle(name: str) -> int:
            children = [
                _node(document, f"{name} {end} wheel", mesh=wheel, translation=[0.0, 0.0, z], rotation=local_y_to_x)
                for end, z in zip(("front", "rear"), AXLE_Z, strict=True)
            ]
            return _node(document, f"{name} axle", translation=[AXLE_X, AXLE_Y, 0.0], children=children)

        left = axle("left")
        right = _node(document, "right side (mirrored)", scale=[-1.0, 1.0, 1.0], children=[axle("right")])
        return _node(document, "wheels", children=[left, right])

    parts["wheels"] = wheels
    children = [build() for name, build in parts.items() if name not in omit]
    gltf.scenes[0].nodes.append(_node(document, "truck", children=children))
    document.save(path)
    return path


# --- The curved, unwrapped surface --------------------------------------------------------------

STAND_SECTIONS = 40
STAND_DOME_CENTRE, STAND_DOME_RADIUS = 0.72, 0.22
STAND_STEM_RADIUS = 0.06
STAND_MATERIAL = (0.75, 0.72, 0.65, 1.0)


def stand_arrays() -> dict[str, np.ndarray]:
    """A helmet stand: a round foot, a stem and a dome on top, each crease its own vertices;
    TEXCOORD_0 wraps round it (u the angle, v along the profile)."""
    meet = STAND_DOME_CENTRE - math.sqrt(STAND_DOME_RADIUS**2 - STAND_STEM_RADIUS**2)  # stem meets dome
    start = math.asin(STAND_STEM_RADIUS / STAND_DOME_RADIUS)
    dome = [
        (
            STAND_DOME_RADIUS * math.sin(angle),
            STAND_DOME_CENTRE - STAND_DOME_RADIUS * math.cos(angle),
        )
        for angle in np.linspace(start, math.pi, 18)
    ]
    dome[-1] = (0.0, STAND_DOME_CENTRE + STAND_DOME_RADIUS)
    runs = [
        [(0.0, 0.0), (0.35, 0.0)],
        [(0.35, 0.0), (0.35, 0.06)],
        [(0.35, 0.06), (STAND_STEM_RADIUS, 0.06)],
        [(STAND_STEM_RADIUS, 0.06), (STAND_STEM_RADIUS, meet)],
        dome,
    ]
    return _revolved(runs, STAND_SECTIONS)


def curved_unwrapped(path: Path) -> Path:
    """The helmet stand, unwrapped by extrutool (xatlas; the atlas goes to TEXCOORD_1 beside the
    wrap-round TEXCOORD_0), with a plain ceramic material."""
    from extrutool.unwrap.unwrap import unwrap_document

    document = empty_document(path)
    material = _material(document, name="ceramic", pbrMetallicRoughness=_pbr(STAND_MATERIAL, 0.0, 0.45))
    mesh = _mesh(document, "stand", [_primitive(document, stand_arrays(), material)])
    document.gltf.scenes[0].nodes.append(_node(document, "helmet stand", mesh=mesh))
    unwrap_document(document)
    document.save(path)
    return path


BUILDERS: dict[str, Callable[[Path], Path]] = {
    "textured_box": textured_box,
    "skinned_mesh": skinned_mesh,
    "truck_like": truck_like,
    "curved_unwrapped": curved_unwrapped,
}
