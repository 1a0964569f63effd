"""Ground truth the renderer under test does not produce: real extruded geometry, rasterised.

The shape sheet's exact polygons are extruded into a solid mesh (trimesh + shapely), placed
under the quad in world space exactly as the material describes it (u along dP/du, v along
dP/dv, depth against the normal), and rasterised by a trivial shader from the test's camera
parameters, projected by tests/camera_math.py (not by the renderer's camera code). Only the GL
context is the renderer's.
"""

from __future__ import annotations

import moderngl
import numpy as np
import shapely
import trimesh

from extrutool.render.context import get_context, park_framebuffer

from .camera_math import CameraParameters, clip_planes, clip_transform

_VERTEX = """
#version 330 core
in vec3 in_position;
uniform mat4 u_view_projection;
void main() { gl_Position = u_view_projection * vec4(in_position, 1.0); }
"""
_FRAGMENT = """
#version 330 core
out vec4 color;
void main() { color = vec4(1.0); }
"""


def extruded_solid(polygons: list[list[np.ndarray]], frame: np.ndarray) -> trimesh.Trimesh:
    """Extrude the (u, v) polygons to z in [0, 1] and map them to world space by the 4x4 ``frame``.

    ``frame`` columns: world per unit u, per unit v, per unit z (depth into the surface), origin.
    """
    solids = []
    for rings in polygons:
        shell, *holes = (np.asarray(ring, np.float64) for ring in rings)
        polygon = shapely.Polygon(shell, holes)
        if not polygon.is_valid:
            polygon = shapely.make_valid(polygon)
        solids.append(trimesh.creation.extrude_polygon(polygon, height=1.0))
    solid = trimesh.util.concatenate(solids)
    solid.apply_transform(frame)
    return solid


def coverage(triangles: np.ndarray, camera: CameraParameters, size: tuple[int, int]) -> np.ndarray:
    """Boolean H x W mask (row 0 at the top) of the pixels the world-space triangles cover."""
    ctx = get_context()
    width, height = size
    program = _program(_FRAGMENT, camera, size, triangles)
    vbo = ctx.buffer(np.ascontiguousarray(triangles, np.float32).tobytes())
    vao = ctx.vertex_array(program, [(vbo, "3f", "in_position")])
    color = ctx.renderbuffer((width, height), 4)
    framebuffer = ctx.framebuffer(color_attachments=[color])
    try:
        framebuffer.use()
        ctx.viewport = (0, 0, width, height)
        framebuffer.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.CULL_FACE | moderngl.DEPTH_TEST)
        vao.render(moderngl.TRIANGLES)
        pixels = np.frombuffer(framebuffer.read(components=4), np.uint8).reshape(height, width, 4)
    finally:
        park_framebuffer()
        for resource in (vao, vbo, program, framebuffer, color):
            resource.release()
    return pixels[::-1, :, 0] > 0


def mesh_triangles(mesh: trimesh.Trimesh) -> np.ndarray:
    return np.asarray(mesh.vertices, np.float64)[np.asarray(mesh.faces)].reshape(-1, 3)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def uv_frame(positions: np.ndarray, uvs: np.ndarray, depth: float) -> np.ndarray:
    """4x4 frame of a planar face from three of its vertices: (u, v, z) -> world.

    Solved directly from the vertices (P = O + u A + v B), independently of the renderer's own
    frame code; z runs into the surface (against the winding's normal) to ``depth`` at z = 1.
    """
    p = np.asarray(positions[:3], np.float64)
    t = np.asarray(uvs[:3], np.float64)
    uv_edges = np.array([t[1] - t[0], t[2] - t[0]])  # rows: (du, dv) of each edge
    world_edges = np.array([p[1] - p[0], p[2] - p[0]])
    a_b = np.linalg.solve(uv_edges, world_edges)  # rows: A (per unit u), B (per unit v)
    normal = np.cross(world_edges[0], world_edges[1])
    normal /= np.linalg.norm(normal)
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2] = a_b[0], a_b[1], -normal * depth
    frame[:3, 3] = p[0] - t[0, 0] * a_b[0] - t[0, 1] * a_b[1]
    return frame


def tiled(polygons: list[list[np.ndarray]], tiles: tuple[int, int]) -> list[list[np.ndarray]]:
    """The polygons repeated ``tiles`` times over the unit square (as the map repeats)."""
    copies = []
    for i in range(tiles[0]):
        for j in range(tiles[1]):
            offset, scale = np.array([i, j], float), np.array(tiles, float)
            copies += [[(np.asarray(ring) + offset) / scale for ring in polygon] for polygon in polygons]
    return copies


def texel_polygons(mask: np.ndarray) -> list[list[np.ndarray]]:
    """The shape a binary map holds exactly: the union of its shape texels' squares, in UV.

    Comparing against it isolates the march from the bake's discretisation of a smooth
    outline (which the polygon ground truth includes).
    """
    height, width = mask.shape
    boxes = []
    for row in range(height):
        edges = np.diff(np.concatenate([[0], mask[row].astype(np.int8), [0]]))
        for start, stop in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True):
            boxes.append(shapely.box(start / width, row / height, stop / width, (row + 1) / height))
    union = shapely.union_all(boxes)
    parts = list(getattr(union, "geoms", [union]))
    return [
        [np.asarray(part.exterior.coords)[:-1], *(np.asarray(hole.coords)[:-1] for hole in part.interiors)]
        for part in parts
    ]


_ID_FRAGMENT = """
#version 330 core
uniform float u_id;
out vec4 color;
void main() { color = vec4(u_id / 255.0, 0.0, 0.0, 1.0); }
"""


def _depth_tested(
    program: moderngl.Program,
    batches: list[tuple[bytes, str, tuple[str, ...], dict]],
    size: tuple[int, int],
    dtype: str,
) -> np.ndarray:
    """Draw each (vertex data, format, attributes, uniforms) batch with a depth test; H x W x 4
    pixels of the colour target (``dtype`` "f1" or "f4"), row 0 at the top."""
    ctx = get_context()
    width, height = size
    color = ctx.renderbuffer((width, height), 4, dtype=dtype)
    depth = ctx.depth_renderbuffer((width, height))
    framebuffer = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
    resources = []
    try:
        framebuffer.use()
        ctx.viewport = (0, 0, width, height)
        framebuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        for data, layout, attributes, uniforms in batches:
            vbo = ctx.buffer(data)
            vao = ctx.vertex_array(program, [(vbo, layout, *attributes)])
            resources += [vao, vbo]
            for name, value in uniforms.items():
                program[name].value = value
            vao.render(moderngl.TRIANGLES)
        pixels = framebuffer.read(components=4, dtype=dtype)
    finally:
        park_framebuffer()
        ctx.disable(moderngl.DEPTH_TEST)
        for resource in (*resources, framebuffer, color, depth):
            resource.release()
    array = np.frombuffer(pixels, np.uint8 if dtype == "f1" else np.float32).reshape(height, width, 4)
    return array[::-1].copy()


def _program(
    fragment: str, camera: CameraParameters, size: tuple[int, int], points: np.ndarray, vertex: str = _VERTEX
) -> moderngl.Program:
    """A program drawing world ``points`` (the triangles' corners, which the clip planes must
    hold where the camera sets none) through ``camera``."""
    program = get_context().program(vertex_shader=vertex, fragment_shader=fragment)
    clip = clip_transform(camera, size, *clip_planes(camera, points))
    program["u_view_projection"].write(clip.astype(np.float32).T.tobytes())
    return program


def visible_ids(meshes: list[np.ndarray], camera: CameraParameters, size: tuple[int, int]) -> np.ndarray:
    """Which of ``meshes`` (world-space triangle lists) is nearest at each pixel: H x W ints,
    1-based in the order given, 0 where none is; rasterised with a depth test."""
    program = _program(_ID_FRAGMENT, camera, size, np.concatenate([np.reshape(m, (-1, 3)) for m in meshes]))
    batches = [
        (np.ascontiguousarray(triangles, np.float32).tobytes(), "3f", ("in_position",), {"u_id": float(number)})
        for number, triangles in enumerate(meshes, start=1)
    ]
    try:
        return _depth_tested(program, batches, size, "f1")[..., 0].astype(int)
    finally:
        program.release()


_NORMAL_VERTEX = """
#version 330 core
in vec3 in_position;
in vec3 in_normal;
uniform mat4 u_view_projection;
out vec3 v_world;
flat out vec3 v_normal;
void main() {
    v_world = in_position;
    v_normal = in_normal;
    gl_Position = u_view_projection * vec4(in_position, 1.0);
}
"""
_NORMAL_FRAGMENT = """
#version 330 core
uniform vec3 u_eye;
in vec3 v_world;
flat in vec3 v_normal;
out vec4 color;
void main() {
    // A visible face faces the eye, whatever the winding of the triangulation.
    color = vec4(dot(v_normal, u_eye - v_world) < 0.0 ? -v_normal : v_normal, 1.0);
}
"""


def visible_normals(triangles: np.ndarray, camera: CameraParameters, size: tuple[int, int]) -> np.ndarray:
    """World normal of the nearest of the world-space ``triangles`` at each pixel, facing the
    eye: H x W x 3 (row 0 at the top), NaN where nothing is drawn; rasterised with a depth test."""
    corners = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    keep = lengths[:, 0] > 0
    normals = np.repeat(normals[keep] / lengths[keep], 3, axis=0)
    data = np.hstack([corners[keep].reshape(-1, 3), normals]).astype(np.float32).tobytes()
    program = _program(_NORMAL_FRAGMENT, camera, size, corners.reshape(-1, 3), _NORMAL_VERTEX)
    program["u_eye"].value = tuple(map(float, camera.eye))
    try:
        pixels = _depth_tested(program, [(data, "3f 3f", ("in_position", "in_normal"), {})], size, "f4")
    finally:
        program.release()
    pixels[pixels[..., 3] == 0, :3] = np.nan
    return pixels[..., :3]


def sunken_floor(frame: np.ndarray) -> np.ndarray:
    """The floor under a face with a floor (emboss, engrave): the UV unit square at z = 1 and the
    rim standing on its edges from z = 0 to z = 1, as world-space triangles (``frame`` as in
    :func:`extruded_solid`)."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    local = [np.array([[*corners[i], 1.0] for i in (0, 1, 2)]), np.array([[*corners[i], 1.0] for i in (0, 2, 3)])]
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        local.append(np.array([[*a, 0.0], [*b, 0.0], [*b, 1.0]]))
        local.append(np.array([[*a, 0.0], [*b, 1.0], [*a, 1.0]]))
    points = np.concatenate(local)
    return points @ frame[:3, :3].T + frame[:3, 3]


_DEPTH_VERTEX = """
#version 330 core
in vec3 in_position;
uniform mat4 u_view_projection;
out vec3 v_world;
void main() {
    v_world = in_position;
    gl_Position = u_view_projection * vec4(in_position, 1.0);
}
"""
_DEPTH_FRAGMENT = """
#version 330 core
uniform vec3 u_origin;
uniform vec3 u_inward;  // the surface's normal, reversed, over the depth: z per unit of world
in vec3 v_world;
out vec4 color;
void main() { color = vec4(dot(v_world - u_origin, u_inward), 0.0, 0.0, 1.0); }
"""


def visible_depths(
    triangles: np.ndarray, camera: CameraParameters, size: tuple[int, int], frame: np.ndarray
) -> np.ndarray:
    """The map-space depth z (0 on the surface, 1 at the extrusion depth) of the nearest of the
    world-space ``triangles`` at each pixel: H x W floats (row 0 at the top), NaN where nothing is."""
    inward = frame[:3, 2] / float(np.dot(frame[:3, 2], frame[:3, 2]))
    program = _program(_DEPTH_FRAGMENT, camera, size, np.reshape(triangles, (-1, 3)), _DEPTH_VERTEX)
    program["u_origin"].value = tuple(map(float, frame[:3, 3]))
    program["u_inward"].value = tuple(map(float, inward))
    data = np.ascontiguousarray(triangles, np.float32).tobytes()
    try:
        pixels = _depth_tested(program, [(data, "3f", ("in_position",), {})], size, "f4")
    finally:
        program.release()
    depths = pixels[..., 0].copy()
    depths[pixels[..., 3] == 0] = np.nan
    return depths


def complement(polygons: list[list[np.ndarray]]) -> list[list[np.ndarray]]:
    """The UV unit square less the polygons (what ``bake --invert`` holds), as polygons."""
    shapes = shapely.union_all([shapely.make_valid(shapely.Polygon(shell, holes)) for shell, *holes in polygons])
    rest = shapely.box(0.0, 0.0, 1.0, 1.0).difference(shapes)
    parts = [part for part in getattr(rest, "geoms", [rest]) if isinstance(part, shapely.Polygon) and part.area > 0]
    return [
        [np.asarray(part.exterior.coords)[:-1], *(np.asarray(hole.coords)[:-1] for hole in part.interiors)]
        for part in parts
    ]
