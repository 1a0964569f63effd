"""The scene ``preview`` renders: world-space primitives with their extrusion materials resolved.

Reading walks the default scene's node tree, decodes accessors with bounds checks and resolves
each material's extrutool extras, so the preview renders exactly what was shipped. (Writing is
:mod:`extrutool.gltf.document` and :mod:`extrutool.gltf.attach`.)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from extrutool.core.camera import Camera
from extrutool.core.errors import InputError
from extrutool.core.fileio import readable_file
from extrutool.gltf.cameras import node_camera
from extrutool.gltf.checks import check_triangle_budget
from extrutool.gltf.constants import SUPPORTED_REQUIRED_EXTENSIONS, TRIANGLE_MODES
from extrutool.gltf.extras import DEFAULT_BASE_COLOR, ExtrusionMaterial, material_from_extras
from extrutool.gltf.mesh import SurfaceMesh
from extrutool.gltf.nodes import primitive_mesh, scene_nodes
from extrutool.gltf.reader import GltfReader, finite_numbers, read_gltf_file


@dataclass(frozen=True)
class Primitive:
    """One drawable primitive in world space, with its extrusion parameters if it has any."""

    mesh: SurfaceMesh
    base_color: tuple[float, float, float, float]
    extrusion: ExtrusionMaterial | None = None
    map_pixels: np.ndarray | None = None  # H x W x 4 as stored: uint8 levels, or float32 in [0, 1]
    double_sided: bool = False


@dataclass(frozen=True)
class Scene:
    primitives: tuple[Primitive, ...]
    #: The asset's own perspective cameras by node name (or camera name), in world space.
    cameras: Mapping[str, Camera] = field(default_factory=dict, compare=False)
    #: Cameras the asset names but extrutool cannot look through, with the reason (an
    #: orthographic one, a yfov out of range): refused when asked for, harmless otherwise.
    camera_problems: Mapping[str, str] = field(default_factory=dict, compare=False)

    @property
    def bounds(self) -> np.ndarray:
        """Bounds of all geometry, grown by the extrusion depth (the volume under the surface)."""
        lows, highs = [], []
        for primitive in self.primitives:
            box = primitive.mesh.bounds
            grow = primitive.extrusion.depth if primitive.extrusion else 0.0
            lows.append(box[0] - grow)
            highs.append(box[1] + grow)
        return np.stack([np.min(lows, axis=0), np.max(highs, axis=0)])


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read a .glb or .gltf into world-space primitives, with extrusion materials resolved."""
    p = readable_file(path)
    gltf, blob = read_gltf_file(p)
    if not gltf.asset or not str(gltf.asset.version).startswith("2."):
        raise InputError("not a glTF 2.0 asset (asset.version must be 2.x)", p)
    unsupported = sorted(set(gltf.extensionsRequired or []) - SUPPORTED_REQUIRED_EXTENSIONS)
    if unsupported:
        raise InputError(f"asset requires unsupported extension(s): {', '.join(unsupported)}", p)
    reader = GltfReader(gltf, p, blob)
    primitives: list[Primitive] = []
    materials: dict[int, tuple] = {}

    def resolve_material(index: int | None) -> tuple:
        if index not in materials:
            if index is None:
                materials[index] = (DEFAULT_BASE_COLOR, None, None, False)
            else:
                material = reader.item(gltf.materials, index, "material")
                pbr = material.pbrMetallicRoughness
                factor = pbr.baseColorFactor if pbr and pbr.baseColorFactor is not None else (1.0, 1.0, 1.0, 1.0)
                checked = finite_numbers(factor, 4)
                if checked is None or not ((checked >= 0) & (checked <= 1)).all():
                    raise InputError(f"material {index}: baseColorFactor must be 4 numbers in [0, 1]", p)
                color = tuple(float(c) for c in checked)
                parsed = material_from_extras(material.extras, p, material.name or f"#{index}")
                pixels = None
                extrusion = None
                if parsed is not None:
                    extrusion, texture_index = parsed
                    pixels = reader.texture_pixels(texture_index)
                    if extrusion.map_region is not None:  # a tile of an atlas
                        x, y, w, h = extrusion.map_region
                        if x + w > pixels.shape[1] or y + h > pixels.shape[0]:
                            raise InputError(
                                f"material {material.name!r}: mapRegion {list(extrusion.map_region)} lies outside "
                                f"the {pixels.shape[1]}x{pixels.shape[0]} extrusion map",
                                p,
                            )
                        pixels = pixels[y : y + h, x : x + w]
                    if pixels.shape[2] != 4:
                        raise InputError(f"material {material.name!r}: extrusion map must be RGBA", p)
                    if (pixels.shape[1], pixels.shape[0]) != extrusion.map_size:
                        raise InputError(
                            f"material {material.name!r}: extrusion map is {pixels.shape[1]}x{pixels.shape[0]}, "
                            f"extras say {extrusion.map_size[0]}x{extrusion.map_size[1]}",
                            p,
                        )
                materials[index] = (color, extrusion, pixels, bool(material.doubleSided))
        return materials[index]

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
                color, extrusion, pixels, double_sided = resolve_material(primitive.material)
                built = primitive_mesh(reader, primitive, extrusion, f"{mesh.name or node.mesh}/{number}")
                primitives.append(Primitive(built.transformed(matrix), color, extrusion, pixels, double_sided))
    if not primitives:
        raise InputError("asset has no triangle meshes to render", p)
    return Scene(tuple(primitives), cameras, camera_problems)
