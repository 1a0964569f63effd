"""Ground truth the renderer under test does not produce: real extruded geometry, rasterised.

The shape sheet's exact polygons are extruded into a solid mesh (trimesh + shapely), placed
under the quad in world space exactly as the material describes it (u along dP/du, v along
dP/dv, depth against the normal), and rasterised with the same camera by a trivial shader.
"""

from __future__ import annotations

import moderngl
import numpy as np
import shapely
import trimesh

from extrutool.camera import Camera
from extrutool.render.context import get_context, park_framebuffer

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


def coverage(triangles: np.ndarray, camera: Camera, size: tuple[int, int]) -> np.ndarray:
    """Boolean H x W mask (row 0 at the top) of the pixels the world-space triangles cover."""
    ctx = get_context()
    width, height = size
    program = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
    program["u_view_projection"].write(camera.view_projection(width / height).astype(np.float32).T.tobytes())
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
