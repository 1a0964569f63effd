"""Ground truth for the render benchmark: an exact ray cast through the solid a map holds.

The solid is the map's shape texels as full-depth prisms under a planar quad (what every
technique is meant to draw). Each pixel's ray enters through the quad, then walks the texel
grid cell by cell (Amanatides and Woo's traversal) until it enters a shape texel (a hit: the
top if it entered there, else a wall at the exact crossing), reaches the floor or leaves the
map (misses: the floor is see-through). No sampling, no step budget: exact for this solid, and
computed without any of the renderer's code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from extrutool.core.camera import Camera


@dataclass(frozen=True)
class Truth:
    """Per pixel (row 0 at the top): hit, depth of the hit (0 top to 1 floor; NaN where none),
    and the world normal of the texel face it hit (unit; NaN where nothing was hit)."""

    hit: np.ndarray
    depth: np.ndarray
    normal: np.ndarray


def quad_frame(positions: np.ndarray, uvs: np.ndarray, normal: np.ndarray, depth: float) -> np.ndarray:
    """4 x 4 (u, v, z) -> world of a planar face, solved from three of its vertices."""
    p = np.asarray(positions[:3], np.float64)
    t = np.asarray(uvs[:3], np.float64)
    per_uv = np.linalg.solve(np.array([t[1] - t[0], t[2] - t[0]]), np.array([p[1] - p[0], p[2] - p[0]]))
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1] = per_uv
    frame[:3, 2] = -np.asarray(normal, np.float64) / np.linalg.norm(normal) * depth
    frame[:3, 3] = p[0] - t[0, 0] * per_uv[0] - t[0, 1] * per_uv[1]
    return frame


def pixel_rays(camera: Camera, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The eye and, per pixel centre (H x W x 3, row 0 at the top), the direction of its ray."""
    width, height = size
    inverse = np.linalg.inv(camera.view_projection(width / height))
    rows, cols = np.mgrid[0:height, 0:width]
    ndc = np.stack(
        [(cols + 0.5) / width * 2 - 1, 1 - (rows + 0.5) / height * 2, -np.ones(rows.shape), np.ones(rows.shape)], -1
    )
    near = ndc @ inverse.T
    eye = np.asarray(camera.eye, np.float64)
    return eye, near[..., :3] / near[..., 3:] - eye


def cast(mask: np.ndarray, frame: np.ndarray, camera: Camera, size: tuple[int, int]) -> Truth:
    """The exact hits of every pixel's ray on the prism solid of ``mask`` under the face
    ``frame`` (from :func:`quad_frame`), seen by ``camera`` at ``size``."""
    width, height = size
    eye, directions = pixel_rays(camera, size)
    directions = directions.reshape(-1, 3)
    to_map = np.linalg.inv(frame[:3, :3])
    origin = to_map @ (eye - frame[:3, 3])
    rays = directions @ to_map.T
    hit, depth, face = _walk(np.ascontiguousarray(mask, np.bool_), origin, rays)
    # Face normals in texel units are covectors: to the world through the inverse transpose of
    # the map frame (texel axes scaled by the map's size).
    rows_, cols_ = mask.shape
    covectors = face * np.array([cols_, rows_, 1.0])
    normals = covectors @ to_map  # (to_map^T c)^T = c^T to_map
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.where(length > 0, length, 1.0), np.nan)
    return Truth(hit.reshape(height, width), depth.reshape(height, width), normals.reshape(height, width, 3))


@numba.njit(cache=True, parallel=True)
def _walk(mask: np.ndarray, origin: np.ndarray, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows, cols = mask.shape
    count = rays.shape[0]
    hit = np.zeros(count, np.bool_)
    depth = np.full(count, np.nan)
    face = np.zeros((count, 3))  # the hit face's outward normal in (texel x, texel y, z)
    for k in numba.prange(count):
        ru, rv, rz = rays[k, 0], rays[k, 1], rays[k, 2]
        if rz <= 0.0:
            continue  # seen from below, or along the face
        t0 = -origin[2] / rz
        if t0 <= 0.0:
            continue
        u, v = origin[0] + t0 * ru, origin[1] + t0 * rv
        if not (0.0 <= u < 1.0 and 0.0 <= v < 1.0):
            continue
        x, y = u * cols, v * rows  # texel coordinates at the entry, z = 0
        dx, dy, dz = ru * cols, rv * rows, rz  # per unit of the ray parameter from the entry
        i, j = min(int(x), cols - 1), min(int(y), rows - 1)  # u * cols may round up to cols
        if mask[j, i]:
            hit[k] = True
            depth[k] = 0.0
            face[k, 2] = -1.0  # the top: out of the surface, against +z (into it)
            continue
        step_i = 1 if dx > 0 else -1
        step_j = 1 if dy > 0 else -1
        next_x = ((i + 1) - x) / dx if dx > 0 else ((i - x) / dx if dx < 0 else np.inf)
        next_y = ((j + 1) - y) / dy if dy > 0 else ((j - y) / dy if dy < 0 else np.inf)
        delta_x = abs(1.0 / dx) if dx != 0 else np.inf
        delta_y = abs(1.0 / dy) if dy != 0 else np.inf
        for _ in range(rows + cols + 2):
            crossed_x = next_x < next_y
            if crossed_x:
                s = next_x
                next_x += delta_x
                i += step_i
            else:
                s = next_y
                next_y += delta_y
                j += step_j
            z = dz * s
            if z > 1.0 or not (0 <= i < cols and 0 <= j < rows):
                break  # the floor (see-through) or out of the map
            if mask[j, i]:
                hit[k] = True
                depth[k] = z
                if crossed_x:
                    face[k, 0] = -step_i  # the wall faces back the way the ray came
                else:
                    face[k, 1] = -step_j
                break
    return hit, depth, face
