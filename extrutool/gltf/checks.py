"""Checks an asset passes before a command rewrites it, and the triangle budget every reader keeps."""

from __future__ import annotations

import pygltflib

from extrutool.core import limits
from extrutool.core.images import CORE_IMAGE_TYPES, check_image_bytes, image_mime
from extrutool.gltf.constants import SUPPORTED_REQUIRED_EXTENSIONS, TRIANGLE_MODES, UNSUPPORTED_EXTENSION_ADVICE
from extrutool.gltf.extras import material_from_extras
from extrutool.gltf.nodes import primitive_mesh, scene_nodes
from extrutool.gltf.reader import GltfReader


def unsupported_extensions_problem(gltf: pygltflib.GLTF2, carried: frozenset[str] = frozenset()) -> str | None:
    """What is wrong with an asset that requires extensions extrutool's readers do not read
    (``carried``: ones the caller passes through unread), with what to do; None when none."""
    unsupported = sorted(set(gltf.extensionsRequired or []) - SUPPORTED_REQUIRED_EXTENSIONS - carried)
    if not unsupported:
        return None
    advice = [UNSUPPORTED_EXTENSION_ADVICE[name] for name in unsupported if name in UNSUPPORTED_EXTENSION_ADVICE]
    if len(advice) < len(unsupported):
        readable = ", ".join(sorted(SUPPORTED_REQUIRED_EXTENSIONS | carried))
        advice.append(f"extrutool reads assets requiring only {readable}")
    return f"asset requires unsupported extension(s): {', '.join(unsupported)} ({'; '.join(advice)})"


def check_required_extensions(reader: GltfReader, carried: frozenset[str] = frozenset()) -> None:
    """Refuse an asset requiring extensions extrutool does not read (:func:`unsupported_extensions_problem`)."""
    problem = unsupported_extensions_problem(reader.gltf, carried)
    if problem:
        raise reader.fail(problem)


def check_triangle_budget(reader: GltfReader, primitives: list[pygltflib.Primitive]) -> None:
    """Refuse, from the accessor counts the file declares and before decoding any, an asset of
    more triangles than the limit (each instance of a mesh counts)."""
    declared = 0
    for primitive in primitives:
        if primitive.mode not in TRIANGLE_MODES or primitive.attributes is None:
            continue
        source = primitive.indices if primitive.indices is not None else primitive.attributes.POSITION
        if source is not None:
            declared += (reader.item(reader.gltf.accessors, source, "accessor").count or 0) // 3
    allowed = limits.current().triangles
    if declared > allowed:
        raise reader.fail(
            f"asset declares {declared:,} triangles, over the limit of {allowed:,} (raise it with --max-triangles)"
        )


def check_asset_input(reader: GltfReader) -> None:
    """The checks :func:`load_scene` makes, for commands that rewrite an asset (apply, unwrap),
    over everything they rewrite: every triangle primitive of every mesh decodes (accessors
    within their buffers, indices within the vertices, finite positions), the scene's node
    hierarchy is sound, every material's extrutool extras parse (a newer schema is refused
    rather than overwritten), and there is something to work on."""
    gltf = reader.gltf
    for index, material in enumerate(gltf.materials or []):
        material_from_extras(material.extras, reader.origin, material.name or f"#{index}")
    for _ in scene_nodes(reader):
        pass  # transforms and hierarchy (no cycles, no shared children)
    for index in range(len(gltf.images or [])):  # carried into the output: readable, within limits
        data = reader.image_bytes(index)
        # Checked from their headers: PNG, JPEG and WebP, which readers decode; KTX2 (which
        # OpenImageIO cannot read) passes through as it is, bounded by the file limit.
        if image_mime(data) in (*CORE_IMAGE_TYPES, "image/webp"):
            check_image_bytes(data, reader.origin, f"image {index}")
    check_triangle_budget(reader, [primitive for mesh in gltf.meshes or [] for primitive in mesh.primitives])
    triangles = 0
    for index, mesh in enumerate(gltf.meshes or []):
        for number, primitive in enumerate(mesh.primitives):
            if primitive.mode in TRIANGLE_MODES:
                triangles += len(primitive_mesh(reader, primitive, None, f"{mesh.name or index}/{number}").indices)
    if not triangles:
        raise reader.fail("asset has no triangles")
