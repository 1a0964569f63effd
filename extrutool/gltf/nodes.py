"""The default scene's node tree and its primitives' geometry, decoded and checked."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib

from extrutool.core.errors import InputError
from extrutool.gltf.compression import decode_draco
from extrutool.gltf.constants import COLOR_COMPONENT_TYPES, FLOAT_COMPONENT, INDEX_COMPONENT_TYPES
from extrutool.gltf.extras import ExtrusionMaterial
from extrutool.gltf.materials import MAX_UV_SETS
from extrutool.gltf.mesh import SurfaceMesh, surface_mesh
from extrutool.gltf.reader import GltfReader, finite_numbers


def _node_matrix(node: pygltflib.Node, index: int, origin: Path) -> np.ndarray:
    """The node's local transform (matrix or TRS), checked: finite and invertible."""

    def fail(problem: str) -> InputError:
        return InputError(f"node {index}: {problem}", origin)

    if node.matrix is not None:
        values = finite_numbers(node.matrix, 16)
        if values is None:
            raise fail("matrix must be 16 finite numbers")
        matrix = values.reshape(4, 4).T  # glTF stores column-major
    else:
        parts = {}
        for name, count, default in (
            ("translation", 3, (0, 0, 0)),
            ("rotation", 4, (0, 0, 0, 1)),
            ("scale", 3, (1, 1, 1)),
        ):
            value = getattr(node, name)
            parts[name] = finite_numbers(default if value is None else value, count)
            if parts[name] is None:
                raise fail(f"{name} must be {count} finite numbers")
        x, y, z, w = parts["rotation"] / max(np.linalg.norm(parts["rotation"]), 1e-30)
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        matrix = np.eye(4)
        matrix[:3, :3] = rotation * parts["scale"]
        matrix[:3, 3] = parts["translation"]
    if abs(np.linalg.det(matrix[:3, :3])) < 1e-30:
        raise fail("transform is singular (a zero scale?)")
    return matrix


def scene_nodes(reader: GltfReader):
    """(index, node, world matrix) of every node of the default scene, depth first; checks the
    hierarchy (no node twice, at most 64 levels) and every transform."""
    gltf, origin = reader.gltf, reader.origin
    visited: set[int] = set()
    stack = []
    scene_index = gltf.scene if gltf.scene is not None else 0
    if gltf.scenes:
        roots = reader.item(gltf.scenes, scene_index, "scene").nodes or []
        stack = [(root, np.eye(4), 0) for root in reversed(roots)]
    while stack:
        node_index, parent, depth = stack.pop()
        if depth > 64:
            raise InputError("node hierarchy is deeper than 64 levels", origin)
        node = reader.item(gltf.nodes, node_index, "node")
        if node_index in visited:  # glTF nodes have one parent; a repeat is a cycle or a DAG bomb
            raise InputError(f"node {node_index} appears more than once in the scene's hierarchy", origin)
        visited.add(node_index)
        matrix = parent @ _node_matrix(node, node_index, origin)
        yield node_index, node, matrix
        stack.extend((child, matrix, depth + 1) for child in reversed(node.children or []))


def primitive_mesh(
    reader: GltfReader, primitive: pygltflib.Primitive, extrusion: ExtrusionMaterial | None, name: str
) -> SurfaceMesh:
    """A primitive's geometry, checked: POSITION, indices, NORMAL, the extrusion's UV set (as
    ``uvs``), and what its glTF material reads: TEXCOORD_0 up to TEXCOORD_3 (the first missing
    set ends them), COLOR_0 and TANGENT. JOINTS_0, WEIGHTS_0 and morph targets are not read:
    the preview draws the bind pose. A Draco-compressed primitive is decoded first (its
    accessors' counts were checked against the limits by the caller's triangle budget)."""
    attributes = primitive.attributes
    if attributes is None or attributes.POSITION is None:
        raise reader.fail(f"primitive {name} has no POSITION")
    decode_draco(reader, primitive, name)
    positions = reader.accessor(attributes.POSITION, ("VEC3",)).astype(np.float32)
    count = len(positions)
    if primitive.indices is not None:
        index_type = reader.item(reader.gltf.accessors, primitive.indices, "accessor").componentType
        if index_type not in INDEX_COMPONENT_TYPES:
            raise reader.fail(f"primitive {name}: indices must be unsigned integers, not componentType {index_type}")
        indices = reader.accessor(primitive.indices, ("SCALAR",)).reshape(-1).astype(np.int64)
    else:
        indices = np.arange(count, dtype=np.int64)
    if len(indices) % 3 or (len(indices) and (indices.min() < 0 or indices.max() >= count)):
        raise reader.fail(f"primitive {name} has indices outside its {count} vertices")
    if not np.isfinite(positions).all():
        raise reader.fail(f"primitive {name} has NaN or infinite positions")

    def attribute(semantic: str, types: tuple[str, ...]) -> np.ndarray | None:
        """The attribute's values (None when the primitive has none), checked: one finite value
        per vertex."""
        accessor = getattr(attributes, semantic, None)
        if accessor is None:
            return None
        kind = reader.item(reader.gltf.accessors, accessor, "accessor").type
        if kind not in types:
            raise reader.fail(f"primitive {name}: {semantic} must be {' or '.join(types)}, not {kind}")
        values = reader.accessor(accessor, types).astype(np.float32)
        if len(values) != count:
            raise reader.fail(
                f"primitive {name} has attributes of different lengths ({semantic}: {len(values)}, POSITION: {count})"
            )
        if not np.isfinite(values).all():
            raise reader.fail(f"primitive {name} has NaN or infinite {semantic} values")
        return values

    uv_sets: list[np.ndarray] = []
    while len(uv_sets) < MAX_UV_SETS and (uv := attribute(f"TEXCOORD_{len(uv_sets)}", ("VEC2",))) is not None:
        uv_sets.append(uv)
    tex_coord = extrusion.tex_coord if extrusion else 0
    uvs = uv_sets[tex_coord] if tex_coord < len(uv_sets) else attribute(f"TEXCOORD_{tex_coord}", ("VEC2",))
    if uvs is None:
        if extrusion is not None:
            raise reader.fail(f"primitive {name} has no TEXCOORD_{tex_coord} for its extrusion material")
        uvs = np.zeros((count, 2), np.float32)
    normals = reader.accessor(attributes.NORMAL, ("VEC3",)) if attributes.NORMAL is not None else None
    if normals is not None and len(normals) != count:
        raise reader.fail(f"primitive {name} has attributes of different lengths")
    if attributes.COLOR_0 is not None:
        component = reader.item(reader.gltf.accessors, attributes.COLOR_0, "accessor")
        if component.componentType not in COLOR_COMPONENT_TYPES or (
            component.componentType != FLOAT_COMPONENT and not component.normalized
        ):
            raise reader.fail(f"primitive {name}: COLOR_0 must be floats, or normalized unsigned bytes or shorts")
    colors = attribute("COLOR_0", ("VEC3", "VEC4"))
    tangents = attribute("TANGENT", ("VEC4",))
    return surface_mesh(
        positions, indices.reshape(-1, 3), uvs, normals, name, uv_sets=uv_sets, colors=colors, tangents=tangents
    )
