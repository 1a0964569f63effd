"""A CPU reference for the march: rays cast through the stored map in numpy, sampled densely.

It reads the same 8-bit map the preview ships, but finds hits by brute force (hundreds of
samples per ray through the extrusion's depth) instead of sphere tracing, so it checks the
shader's stepping, exits and refinement against the field they are meant to trace. Planar
quads in the XY plane facing +Z with upright UVs (``builtin.quad``) only.
"""

from __future__ import annotations

import numpy as np

from .camera_math import CameraParameters, pixel_rays


def _bilinear(channel: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    height, width = channel.shape
    fx, fy = u * width - 0.5, v * height - 0.5
    x0 = np.clip(np.floor(fx).astype(int), 0, width - 1)
    y0 = np.clip(np.floor(fy).astype(int), 0, height - 1)
    x1, y1 = np.clip(x0 + 1, 0, width - 1), np.clip(y0 + 1, 0, height - 1)
    tx, ty = np.clip(fx - x0, 0, 1), np.clip(fy - y0, 0, 1)
    top = channel[y0, x0] * (1 - tx) + channel[y0, x1] * tx
    bottom = channel[y1, x0] * (1 - tx) + channel[y1, x1] * tx
    return top * (1 - ty) + bottom * ty


def cast_hits(
    rgba8: np.ndarray,
    max_distance: float,
    size_m: tuple[float, float],
    depth: float,
    camera: CameraParameters,
    image_size: tuple[int, int],
    *,
    outward: float = 0.0,
    samples: int = 400,
) -> tuple[np.ndarray, np.ndarray]:
    """(hit, hit depth): H x W, whether the pixel's ray meets the extrusion, and the depth of
    the first sample inside it (0 on the polygon to 1 at ``depth``; NaN where nothing is hit)."""
    eye, direction = pixel_rays(camera, image_size)
    pixels = direction.shape[:2]
    shape = rgba8[..., 3] >= 128
    distance = rgba8[..., 2].astype(np.float64) / 255.0 * max_distance
    hit = np.zeros(pixels, bool)
    hit_depth = np.full(pixels, np.nan)
    entered = np.zeros(pixels, bool)
    for k in range(samples + 1):
        z = -depth * k / samples
        along = (z - eye[2]) / direction[..., 2]
        point = eye + direction * along[..., None]
        u = point[..., 0] / size_m[0] + 0.5
        v = 0.5 - point[..., 1] / size_m[1]
        inside_quad = (u >= 0) & (u < 1) & (v >= 0) & (v < 1) & (along > 0)
        if k == 0:
            entered = inside_quad  # only rays that come in through the polygon
        if outward > 0:
            solid = _bilinear(distance, np.clip(u, 0, 1), np.clip(v, 0, 1)) <= outward
        else:
            h, w = shape.shape
            solid = shape[np.clip((v * h).astype(int), 0, h - 1), np.clip((u * w).astype(int), 0, w - 1)]
        new = entered & inside_quad & solid & ~hit
        hit_depth[new] = k / samples
        hit |= new
    return hit, hit_depth


def cast_shadows(
    rgba8: np.ndarray,
    size_m: tuple[float, float],
    depth: float,
    camera: CameraParameters,
    image_size: tuple[int, int],
    light: tuple[float, float, float],
    *,
    samples: int = 400,
) -> tuple[np.ndarray, np.ndarray]:
    """(wall hit, shadowed): per pixel, whether the ray's first hit is on a wall, and whether
    a ray from just before that hit towards ``light`` meets the shape before the top (z = 0)."""
    eye, direction = pixel_rays(camera, image_size)
    pixels = direction.shape[:2]
    shape = rgba8[..., 3] >= 128
    h, w = shape.shape

    def solid_at(point: np.ndarray) -> np.ndarray:
        u = point[..., 0] / size_m[0] + 0.5
        v = 0.5 - point[..., 1] / size_m[1]
        inside = (u >= 0) & (u < 1) & (v >= 0) & (v < 1) & (point[..., 2] <= 0) & (point[..., 2] >= -depth)
        texel = shape[np.clip((v * h).astype(int), 0, h - 1), np.clip((u * w).astype(int), 0, w - 1)]
        return inside & texel

    found = np.zeros(pixels, bool)
    wall = np.zeros(pixels, bool)
    before = np.zeros((*pixels, 3))
    previous = None
    for k in range(samples + 1):
        z = -depth * k / samples
        point = eye + direction * ((z - eye[2]) / direction[..., 2])[..., None]
        if k == 0:
            u, v = point[..., 0] / size_m[0] + 0.5, 0.5 - point[..., 1] / size_m[1]
            entered = (u >= 0) & (u < 1) & (v >= 0) & (v < 1)
        new = entered & ~found & solid_at(point)
        if k > 0:
            wall |= new
            before[new] = previous[new]
        found |= new
        previous = point
    to_light = np.asarray(light, np.float64) / np.linalg.norm(light)
    shadowed = np.zeros(pixels, bool)
    rise = -before[..., 2] / to_light[2]  # path length up to z = 0
    for k in range(1, samples + 1):
        point = before + to_light * (rise * k / samples)[..., None]
        shadowed |= wall & solid_at(point)
    return wall, shadowed


def cast_floor_shadows(
    rgba8: np.ndarray,
    size_m: tuple[float, float],
    depth: float,
    camera: CameraParameters,
    image_size: tuple[int, int],
    light: tuple[float, float, float],
    *,
    samples: int = 400,
) -> tuple[np.ndarray, np.ndarray]:
    """(floor hit, shadowed) for a material with a floor: per pixel, whether the ray reaches the
    floor (z = -depth) inside the quad without meeting the shape, and whether a ray from that
    floor point towards ``light`` meets the shape, or the floor's rim (the quad's edges, below
    the surface), before it leaves through the top (z = 0)."""
    eye, direction = pixel_rays(camera, image_size)
    shape = rgba8[..., 3] >= 128
    h, w = shape.shape

    def uv_of(point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return point[..., 0] / size_m[0] + 0.5, 0.5 - point[..., 1] / size_m[1]

    def in_square(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return (u >= 0) & (u < 1) & (v >= 0) & (v < 1)

    def shape_at(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return shape[np.clip((v * h).astype(int), 0, h - 1), np.clip((u * w).astype(int), 0, w - 1)]

    blocked = np.zeros(direction.shape[:2], bool)  # the view ray met the shape or the rim first
    for k in range(samples + 1):
        z = -depth * k / samples
        point = eye + direction * ((z - eye[2]) / direction[..., 2])[..., None]
        u, v = uv_of(point)
        if k == 0:
            entered = in_square(u, v)
        blocked |= entered & (~in_square(u, v) | shape_at(u, v))
    floor_point = eye + direction * ((-depth - eye[2]) / direction[..., 2])[..., None]
    floor = entered & ~blocked
    to_light = np.asarray(light, np.float64) / np.linalg.norm(light)
    rise = depth / to_light[2]  # path length from the floor up to z = 0
    shadowed = np.zeros_like(floor)
    for k in range(1, samples + 1):
        point = floor_point + to_light * (rise * k / samples)
        u, v = uv_of(point)
        shadowed |= floor & (~in_square(u, v) | shape_at(u, v))
    return floor, shadowed
