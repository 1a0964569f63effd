"""Procedurally made assets that look like real ones, written as glTF by hand (pygltflib), so
the pipeline is tested on inputs it did not write itself: boxes with shared and with split
vertices, a cylinder, an icosphere, a mesh with two materials, nested node transforms, mirrored
UVs, and the things a real asset carries (textures, extras, an animation, vertex colours)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pygltflib
import trimesh

from extrutool.demo import builtin
from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import empty_document

RED_PNG_SIZE = 4


def _planar_uvs(vertices: np.ndarray) -> np.ndarray:
    """UVs from the x and y coordinates, scaled into the unit square."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    span = np.maximum(high - low, 1e-9)
    return np.column_stack([(vertices[:, 0] - low[0]) / span[0], (vertices[:, 1] - low[1]) / span[1]])


def _add_primitive(document, vertices, faces, *, uvs=None, normals=None, colors=None, material=None):
    attributes = pygltflib.Attributes(POSITION=document.add_accessor(vertices.astype(np.float32), bounds=True))
    if normals is not None:
        attributes.NORMAL = document.add_accessor(normals.astype(np.float32))
    if uvs is not None:
        attributes.TEXCOORD_0 = document.add_accessor(uvs.astype(np.float32))
    if colors is not None:
        attributes.COLOR_0 = document.add_accessor(colors.astype(np.uint8), normalized=True)
    indices = document.add_accessor(faces.reshape(-1).astype(np.uint16), target=ELEMENT_ARRAY_BUFFER)
    return pygltflib.Primitive(attributes=attributes, indices=indices, material=material)


def _node(document, primitives, name, **transform) -> int:
    gltf = document.gltf
    gltf.meshes.append(pygltflib.Mesh(name=name, primitives=primitives))
    gltf.nodes.append(pygltflib.Node(mesh=len(gltf.meshes) - 1, name=name, **transform))
    return len(gltf.nodes) - 1


def _mesh_asset(path: Path, mesh: trimesh.Trimesh, *, uvs: bool = True, normals: bool = True) -> Path:
    document = empty_document(path)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    primitive = _add_primitive(
        document,
        vertices,
        faces,
        uvs=_planar_uvs(vertices) if uvs else None,
        normals=np.asarray(mesh.vertex_normals) if normals else None,
    )
    document.gltf.scenes[0].nodes.append(_node(document, [primitive], path.stem))
    document.save(path)
    return path


def shared_box(path: Path) -> Path:
    """A box whose 8 corners are shared by its faces (smooth normals, no UVs)."""
    return _mesh_asset(path, trimesh.creation.box(extents=(1.0, 0.6, 0.4)), uvs=False)


def split_box(path: Path) -> Path:
    """A box with 24 vertices (each face its own), flat normals and per-face unit UVs."""
    document = empty_document(path)
    vertices, faces, uvs, normals = [], [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u_axis, v_axis = np.roll(np.eye(3), 1, axis=0)[axis], np.roll(np.eye(3), 2, axis=0)[axis]
            if sign < 0:
                u_axis = -u_axis
            base = len(vertices)
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                corner = 0.5 * normal + (du - 0.5) * u_axis + (0.5 - dv) * v_axis
                vertices.append(corner * (1.0, 0.6, 0.4))
                uvs.append((du, dv))
                normals.append(normal)
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    primitive = _add_primitive(
        document, np.array(vertices), np.array(faces), uvs=np.array(uvs, float), normals=np.array(normals)
    )
    document.gltf.scenes[0].nodes.append(_node(document, [primitive], "split box"))
    document.save(path)
    return path


def cylinder(path: Path) -> Path:
    return _mesh_asset(path, trimesh.creation.cylinder(radius=0.4, height=1.0, sections=32))


def icosphere(path: Path, subdivisions: int = 3) -> Path:
    return _mesh_asset(path, trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.5))


def rich_asset(path: Path) -> Path:
    """What a real asset carries: two materials on two primitives of one mesh (one with a
    base colour texture and its own extras), nested node transforms, vertex colours, an
    animation, and extras on the asset's nodes."""
    document = empty_document(path)
    gltf = document.gltf
    texture_pixels = np.zeros((RED_PNG_SIZE, RED_PNG_SIZE, 4), np.uint8)
    texture_pixels[..., 0] = texture_pixels[..., 3] = 255
    image = document.add_png(texture_pixels, "red")
    gltf.samplers.append(pygltflib.Sampler())
    gltf.textures.append(pygltflib.Texture(source=image, sampler=0, name="red"))
    gltf.materials += [
        pygltflib.Material(
            name="painted",
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorTexture=pygltflib.TextureInfo(index=0)),
            extras={"game": {"surface": "metal"}},
        ),
        pygltflib.Material(
            name="panel",
            pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(baseColorFactor=[0.2, 0.5, 0.9, 1.0]),
            extras={"game": {"surface": "wood"}},
        ),
    ]
    quad_vertices = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]])
    quad_faces = np.array([[0, 1, 2], [0, 2, 3]])
    quad_uvs = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    colors = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [255, 255, 255, 255]])
    first = _add_primitive(
        document, quad_vertices, quad_faces, uvs=quad_uvs, normals=normals, colors=colors, material=0
    )
    second = _add_primitive(
        document, np.add(quad_vertices, [1.2, 0.0, 0.0]), quad_faces, uvs=quad_uvs, normals=normals, material=1
    )
    child = _node(document, [first, second], "panels", translation=[0.0, 0.3, 0.0], scale=[1.0, 2.0, 1.0])
    gltf.nodes[child].extras = {"editor": {"locked": True}}
    rotation = [0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)]
    gltf.nodes.append(pygltflib.Node(name="root", children=[child], rotation=rotation, translation=[0.2, 0.0, -1.0]))
    gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)
    times = document.add_accessor(np.array([0.0, 1.0], np.float32), target=None, bounds=True)
    values = document.add_accessor(np.array([[0.2, 0.0, -1.0], [0.2, 0.5, -1.0]], np.float32), target=None)
    gltf.animations.append(
        pygltflib.Animation(
            name="lift",
            samplers=[pygltflib.AnimationSampler(input=times, output=values)],
            channels=[
                pygltflib.AnimationChannel(
                    sampler=0, target=pygltflib.AnimationChannelTarget(node=len(gltf.nodes) - 1, path="translation")
                )
            ],
        )
    )
    document.save(path)
    return path


def mirrored_quads(path: Path) -> Path:
    """Two quads side by side, the second with its UVs mirrored in u (as mirrored halves of a
    symmetric model are)."""
    document = empty_document(path)
    vertices = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 0.5, 0.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    uvs = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    mirrored = uvs * [-1.0, 1.0] + [1.0, 0.0]
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    left = _add_primitive(document, vertices - [0.55, 0.0, 0.0], faces, uvs=uvs, normals=normals)
    right = _add_primitive(document, np.add(vertices, [0.55, 0.0, 0.0]), faces, uvs=mirrored, normals=normals)
    document.gltf.scenes[0].nodes.append(_node(document, [left, right], "mirrored"))
    document.save(path)
    return path


BUILDERS = {
    "shared-box": shared_box,
    "split-box": split_box,
    "cylinder": cylinder,
    "icosphere": icosphere,
    "rich": rich_asset,
    "mirrored": mirrored_quads,
}


def obj_quad(path: Path, material: str, mtl: str) -> Path:
    """builtin.quad() as an OBJ drawn with ``material`` of an MTL beside it (``path`` with the
    suffix .mtl) whose material holds the lines ``mtl``."""
    builtin.write_obj(builtin.quad(), path)
    library = path.with_suffix(".mtl")
    library.write_text(f"newmtl {material}\n{mtl}\n")
    path.write_text(f"mtllib {library.name}\nusemtl {material}\n" + path.read_text())
    return path


def world_triangles_of(vertices: np.ndarray, faces: np.ndarray, matrix: np.ndarray | None = None) -> np.ndarray:
    """The fingerprint of :func:`world_triangles` for arrays."""
    matrix = np.eye(4) if matrix is None else np.asarray(matrix)
    corners = np.asarray(vertices, np.float64)[np.asarray(faces)]
    corners = np.round(corners @ matrix[:3, :3].T + matrix[:3, 3], 5)
    order = np.lexsort((corners[..., 2], corners[..., 1], corners[..., 0]), axis=-1)
    stacked = np.take_along_axis(corners, order[..., None], axis=1).reshape(-1, 9)
    return stacked[np.lexsort(stacked.T[::-1])]


def world_triangles(path: Path) -> np.ndarray:
    """Every triangle of the asset's default scene in world space, corners sorted, triangles
    sorted: a fingerprint of its geometry that vertex splitting and re-indexing do not change."""
    scene = trimesh.load(str(path), force="scene", process=False)
    triangles = [
        world_triangles_of(scene.geometry[name].vertices, scene.geometry[name].faces, matrix)
        for matrix, name in (scene.graph[node] for node in scene.graph.nodes_geometry)
    ]
    stacked = np.concatenate(triangles)
    return stacked[np.lexsort(stacked.T[::-1])]
