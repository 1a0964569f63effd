"""The scene ``preview`` renders: world-space primitives with their extrusion materials resolved.

Reading walks the default scene's node tree, decodes accessors with bounds checks, reads each
material's glTF shading inputs (:mod:`extrutool.gltf.materials`) and resolves its extrutool
extras, so the preview renders exactly what was shipped. (Writing is
:mod:`extrutool.gltf.document` and :mod:`extrutool.gltf.attach`.)
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np

from extrutool.core.camera import Camera
from extrutool.core.errors import InputError
from extrutool.core.fileio import readable_file
from extrutool.gltf.cameras import node_camera
from extrutool.gltf.checks import check_required_extensions, check_triangle_budget
from extrutool.gltf.constants import TRIANGLE_MODES
from extrutool.gltf.extras import ExtrusionMaterial, material_from_extras
from extrutool.gltf.fallback import FALLBACK_SLOT_FIELDS, is_fallback_texture
from extrutool.gltf.identity import (
    REPAIR_FIX,
    REWRITE_CAUSE,
    MapLinkWarning,
    check_link_fits,
    find_linked_image,
    map_image_fits,
    rgba_texels,
    texel_digest,
)
from extrutool.gltf.materials import SLOT_FIELDS, SurfaceMaterial, material_label, read_material
from extrutool.gltf.mesh import SurfaceMesh
from extrutool.gltf.nodes import primitive_mesh, scene_nodes
from extrutool.gltf.reader import GltfReader, read_gltf_file


@dataclass(frozen=True)
class Primitive:
    """One drawable primitive in world space: its glTF material, and its extrusion parameters
    and maps if it has any."""

    mesh: SurfaceMesh
    material: SurfaceMaterial = field(default_factory=SurfaceMaterial)  # the spec's default material
    extrusion: ExtrusionMaterial | None = None
    map_pixels: np.ndarray | None = None  # H x W x 4 as stored: uint8 levels, or float32 in [0, 1]
    chart_pixels: np.ndarray | None = None  # H x W x 4 uint8: the extrusion's chart map, if any

    @property
    def base_color(self) -> tuple[float, float, float, float]:
        """The material's linear RGBA base colour factor."""
        return self.material.base_color

    @property
    def double_sided(self) -> bool:
        return self.material.double_sided


@dataclass(frozen=True)
class Scene:
    primitives: tuple[Primitive, ...]
    #: The asset's own perspective cameras by node name (or camera name), in world space.
    cameras: Mapping[str, Camera] = field(default_factory=dict, compare=False)
    #: Cameras the asset names but extrutool cannot look through, with the reason (an
    #: orthographic one, a yfov out of range): refused when asked for, harmless otherwise.
    camera_problems: Mapping[str, str] = field(default_factory=dict, compare=False)
    #: The pixels of every texture the primitives' materials read, by glTF texture index: H x W
    #: x 4 (grey replicated to RGB, opaque where the image has no alpha), uint8 levels for 8-bit
    #: images and float32 in [0, 1] for 16-bit ones. Extrusion maps are the primitives' own.
    textures: Mapping[int, np.ndarray] = field(default_factory=dict, compare=False)

    @property
    def surface_bounds(self) -> np.ndarray:
        """Bounds of the surfaces themselves: what a camera frames. Extrusions go into the
        surface and are seen through it, so they need no room of their own in the picture (a
        depth far too large for the part would otherwise frame a speck)."""
        boxes = np.stack([primitive.mesh.bounds for primitive in self.primitives])
        return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])

    @property
    def bounds(self) -> np.ndarray:
        """Bounds of all geometry, grown by the extrusion depth (the volume under the surface):
        what the clip planes must hold."""
        lows, highs = [], []
        for primitive in self.primitives:
            box = primitive.mesh.bounds
            grow = primitive.extrusion.depth if primitive.extrusion else 0.0
            lows.append(box[0] - grow)
            highs.append(box[1] + grow)
        return np.stack([np.min(lows, axis=0), np.max(highs, axis=0)])


@dataclass(frozen=True)
class ResolvedMaterial:
    """What one glTF material gives each primitive that uses it."""

    surface: SurfaceMaterial = field(default_factory=SurfaceMaterial)
    extrusion: ExtrusionMaterial | None = None
    map_pixels: np.ndarray | None = None
    chart_pixels: np.ndarray | None = None


def resolve_material(reader: GltfReader, index: int | None) -> ResolvedMaterial:
    """Material ``index`` (None: the specification's default material) read whole: its shading
    inputs and, when its extras carry one, its extrusion with the maps it names."""
    if index is None:
        return ResolvedMaterial()
    gltf = reader.gltf
    material = reader.item(gltf.materials, index, "material")
    surface = read_material(material, index, reader.origin, gltf.textures or [], gltf.samplers or [])
    parsed = material_from_extras(material.extras, reader.origin, material.name or f"#{index}")
    if parsed is None:
        return ResolvedMaterial(surface)
    surface = _without_fallback(reader, surface, parsed.fallbacks)
    label = material_label(material, index)
    fits = map_image_fits(parsed.material.map_size, parsed.material.map_region)
    map_pixels = _linked_pixels(reader, label, "extrusionMap", parsed.map_texture, parsed.map_digest, fits)
    chart = None
    if parsed.chart_texture is not None:
        chart_pixels = _linked_pixels(reader, label, "chartMap", parsed.chart_texture, parsed.chart_digest)
        chart = _chart_map(reader, label, parsed.chart_texture, chart_pixels)
    return ResolvedMaterial(surface, parsed.material, _extrusion_map(reader, label, parsed.material, map_pixels), chart)


def _linked_pixels(
    reader: GltfReader,
    label: str,
    field: str,
    texture: int,
    digest: str | None,
    fits: Callable[[int, int], bool] | None = None,
) -> np.ndarray:
    """The pixels of the map ``extras.extrutool.<field>`` links to: checked against its digest
    and found again by it when the index went stale (:mod:`extrutool.gltf.identity`; ``fits``
    the image sizes that can be the map's). A link written before maps carried a digest can
    only be trusted, once its image's header shows a size the map can have."""
    if digest is None:
        check_link_fits(reader, label, field, texture, fits)
        return reader.texture_pixels(texture)
    found = find_linked_image(reader, label, field, texture, digest, fits)
    if found.stale:
        warnings.warn(
            f"{reader.origin}: {found.stale} and is used instead ({REWRITE_CAUSE}; {REPAIR_FIX})",
            MapLinkWarning,
            stacklevel=2,
        )
    return found.pixels


def _without_fallback(reader: GltfReader, surface: SurfaceMaterial, fallbacks: Mapping[str, str]) -> SurfaceMaterial:
    """An extruded material as extrutool draws it: without the fallback textures ``apply`` added
    for viewers that know nothing of extrutool (the shape mask, with the MASK alpha mode it
    brought, and the baked normal map); the march draws what they stand for. ``fallbacks`` are
    the extras' digests of them (:func:`~extrutool.gltf.fallback.is_fallback_texture`)."""
    dropped: dict[str, object] = {}
    textures = reader.gltf.textures or []
    for slot, ref in surface.textures().items():
        texture = textures[ref.texture]
        expected = fallbacks.get(FALLBACK_SLOT_FIELDS.get(slot, ""))
        if is_fallback_texture(
            slot,
            texture.name,
            texture.extras,
            expected_digest=expected,
            digest=partial(_digest_of, reader, ref.texture),
        ):
            dropped[f"{slot}_texture"] = None
            if slot == "base_color" and surface.alpha_mode == "MASK":
                dropped["alpha_mode"] = "OPAQUE"
    return replace(surface, **dropped) if dropped else surface


def _digest_of(reader: GltfReader, texture: int) -> str | None:
    try:
        return texel_digest(reader.texture_pixels(texture))
    except InputError:
        return None  # the material reader reports an image it cannot decode, where it draws it


def _chart_map(reader: GltfReader, label: str, texture_index: int, pixels: np.ndarray) -> np.ndarray:
    """The chart map's texels, checked: 8-bit RGBA, chart numbers in R and G (docs/format.md)."""
    if pixels.dtype != np.uint8 or pixels.shape[2] != 4:
        raise InputError(f"{label}: chart map must be an 8-bit RGBA image", reader.origin)
    # Its alpha is opaque everywhere: a texture that is not (a colour texture the link was
    # renumbered onto by another tool) would stop the march at made-up chart edges.
    if not (pixels[..., 3] == 255).all():
        raise InputError(
            f"{label}: chartMap texture {texture_index} is not a chart map (its alpha is not "
            "opaque everywhere); was the asset's texture list rewritten by another tool?",
            reader.origin,
        )
    return pixels


def _extrusion_map(reader: GltfReader, label: str, extrusion: ExtrusionMaterial, pixels: np.ndarray) -> np.ndarray:
    """The extrusion map's texels (its tile, on an atlas), checked against the extras."""
    p = reader.origin
    if extrusion.map_region is not None:  # a tile of an atlas
        x, y, w, h = extrusion.map_region
        if x + w > pixels.shape[1] or y + h > pixels.shape[0]:
            raise InputError(
                f"{label}: mapRegion {list(extrusion.map_region)} lies outside "
                f"the {pixels.shape[1]}x{pixels.shape[0]} extrusion map",
                p,
            )
        pixels = pixels[y : y + h, x : x + w]
    if pixels.shape[2] != 4:
        raise InputError(f"{label}: extrusion map must be RGBA", p)
    if (pixels.shape[1], pixels.shape[0]) != extrusion.map_size:
        raise InputError(
            f"{label}: extrusion map is {pixels.shape[1]}x{pixels.shape[0]}, "
            f"extras say {extrusion.map_size[0]}x{extrusion.map_size[1]}",
            p,
        )
    return pixels


def _check_uv_sets(mesh: SurfaceMesh, surface: SurfaceMaterial, label: str, p: os.PathLike[str] | str) -> None:
    """Every UV set the material's textures read is one the primitive has."""
    for slot, ref in surface.textures().items():
        if ref.tex_coord >= len(mesh.uv_sets):
            raise InputError(
                f"primitive {mesh.name}: {label} reads TEXCOORD_{ref.tex_coord} ({SLOT_FIELDS[slot]}), "
                "which the primitive does not have",
                p,
            )


def _decode_textures(reader: GltfReader, surface: SurfaceMaterial, label: str, textures: dict[int, np.ndarray]) -> None:
    """Add the material's textures, decoded as RGBA, to ``textures`` (each decoded once)."""
    for slot, ref in surface.textures().items():
        if ref.texture in textures:
            continue
        try:
            textures[ref.texture] = rgba_texels(reader.texture_pixels(ref.texture))
        except InputError as error:  # name the texture: the reader's message names only the image
            raise InputError(
                f"{label}: {SLOT_FIELDS[slot]} texture {ref.texture}: {error.message}", reader.origin
            ) from None


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read a .glb or .gltf into world-space primitives, with materials and extrusions resolved."""
    p = readable_file(path)
    gltf, blob = read_gltf_file(p)
    if not gltf.asset or not str(gltf.asset.version).startswith("2."):
        raise InputError("not a glTF 2.0 asset (asset.version must be 2.x)", p)
    reader = GltfReader(gltf, p, blob)
    check_required_extensions(reader)
    primitives: list[Primitive] = []
    materials: dict[int | None, ResolvedMaterial] = {}
    textures: dict[int, np.ndarray] = {}

    drawn = [reader.item(gltf.meshes, node.mesh, "mesh") for _, node, _ in scene_nodes(reader) if node.mesh is not None]
    check_triangle_budget(reader, [primitive for mesh in drawn for primitive in mesh.primitives])
    cameras: dict[str, Camera] = {}
    camera_problems: dict[str, str] = {}
    for node_index, node, matrix in scene_nodes(reader):
        if node.camera is not None:
            name, view = node_camera(reader, node, node_index, matrix)
            if name not in cameras and name not in camera_problems:
                if isinstance(view, Camera):
                    cameras[name] = view
                else:
                    camera_problems[name] = view
        if node.mesh is not None:
            mesh = reader.item(gltf.meshes, node.mesh, "mesh")
            for number, primitive in enumerate(mesh.primitives):
                if primitive.mode not in TRIANGLE_MODES:
                    continue  # points and lines have no surface to extrude
                if primitive.material not in materials:
                    materials[primitive.material] = resolve_material(reader, primitive.material)
                resolved = materials[primitive.material]
                built = primitive_mesh(reader, primitive, resolved.extrusion, f"{mesh.name or node.mesh}/{number}")
                if primitive.material is not None:
                    label = material_label(gltf.materials[primitive.material], primitive.material)
                    _check_uv_sets(built, resolved.surface, label, p)
                    _decode_textures(reader, resolved.surface, label, textures)
                primitives.append(
                    Primitive(
                        built.transformed(matrix),
                        resolved.surface,
                        resolved.extrusion,
                        resolved.map_pixels,
                        resolved.chart_pixels,
                    )
                )
    if not primitives:
        raise InputError("asset has no triangle meshes to render", p)
    return Scene(tuple(primitives), cameras, camera_problems, textures)
