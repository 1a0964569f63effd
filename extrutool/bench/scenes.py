"""Analytic test scenes: shapes whose exact outline, distances and normals are known.

Coverage is box-filtered by supersampling, so anti-aliased inputs are what a renderer of the
analytic shape would produce; the truth comes from the geometry, never from a transform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from extrutool.demo.builtin import rasterize

#: A 5 x 7 block font for the bench's "text" maps (the paper's Table 1 has a text map).
_GLYPHS = {
    "A": ["01110", "10001", "10001", "11111", "10001", "10001", "10001"],
    "E": ["11111", "10000", "10000", "11110", "10000", "10000", "11111"],
    "G": ["01111", "10000", "10000", "10011", "10001", "10001", "01111"],
    "I": ["11111", "00100", "00100", "00100", "00100", "00100", "11111"],
    "L": ["10000", "10000", "10000", "10000", "10000", "10000", "11111"],
    "M": ["10001", "11011", "10101", "10101", "10001", "10001", "10001"],
    "N": ["10001", "11001", "10101", "10011", "10001", "10001", "10001"],
    "O": ["01110", "10001", "10001", "10001", "10001", "10001", "01110"],
    "P": ["11110", "10001", "10001", "11110", "10000", "10000", "10000"],
    "R": ["11110", "10001", "10001", "11110", "10100", "10010", "10001"],
    "S": ["01111", "10000", "10000", "01110", "00001", "00001", "11110"],
    "T": ["11111", "00100", "00100", "00100", "00100", "00100", "00100"],
    "U": ["10001", "10001", "10001", "10001", "10001", "10001", "01110"],
    "X": ["10001", "10001", "01010", "00100", "01010", "10001", "10001"],
    " ": ["00000"] * 7,
}
TEXT_LINES = ("EXTRUSION", "MAPPING", "PER PIXEL")


def text_mask(size: int) -> np.ndarray:
    """Three lines of block capitals filling the map (about 20% shape)."""
    mask = np.zeros((size, size), bool)
    cell = size // (len(max(TEXT_LINES, key=len)) * 6 + 2)
    for line_number, line in enumerate(TEXT_LINES):
        top = cell * (2 + line_number * 10)
        for index, char in enumerate(line):
            left = cell * (1 + index * 6)
            for row, bits in enumerate(_GLYPHS[char]):
                for col, bit in enumerate(bits):
                    if bit == "1":
                        mask[top + row * cell : top + (row + 1) * cell, left + col * cell : left + (col + 1) * cell] = (
                            True
                        )
    return mask


def shapes_mask(size: int, seed: int = 7) -> np.ndarray:
    """Random disks and rotated rectangles (the paper's "shapes" map), exact at texel centres."""
    # Overlaps would cancel under the even-odd rule: rasterise one by one and unite.
    mask = np.zeros((size, size), bool)
    for polygon in _shape_polygons(seed):
        low, high = polygon[0].min(axis=0), polygon[0].max(axis=0)
        col0, row0 = np.clip(np.floor(low * size).astype(int) - 1, 0, size)
        col1, row1 = np.clip(np.ceil(high * size).astype(int) + 1, 0, size)
        mask[row0:row1, col0:col1] |= rasterize([polygon], size, size, (row0, row1, col0, col1))
    return mask


def shapes_coverage(size: int, seed: int = 7, supersample: int = 4) -> np.ndarray:
    """The same shapes, anti-aliased: box-filtered from a ``supersample``-times finer raster."""
    fine = shapes_mask(size * supersample, seed)
    return fine.reshape(size, supersample, size, supersample).mean(axis=(1, 3), dtype=np.float32)


def _shape_polygons(seed: int) -> list:
    rng = np.random.default_rng(seed)
    polygons = []
    for _ in range(24):
        cx, cy = rng.uniform(0.08, 0.92, 2)
        if rng.random() < 0.5:
            r = rng.uniform(0.02, 0.08)
            angles = np.linspace(0, 2 * math.pi, 96, endpoint=False)
            polygons.append([np.column_stack([cx + r * np.cos(angles), cy + r * np.sin(angles)])])
        else:
            w, h, a = rng.uniform(0.02, 0.12), rng.uniform(0.01, 0.06), rng.uniform(0, math.pi)
            corners = np.array([(-w, -h), (w, -h), (w, h), (-w, h)]) @ np.array(
                [[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]
            )
            polygons.append([corners + np.array([cx, cy])])
    return polygons


@dataclass(frozen=True)
class AnalyticScene:
    """A shape with its box-filtered coverage, the true signed distance and outward normal at
    every texel centre (texel units), and where the normal is ill-defined (near ridges)."""

    coverage: np.ndarray
    signed_distance: np.ndarray
    normal: np.ndarray
    ambiguous: np.ndarray


def _supersampled(inside, size: int, samples: int) -> np.ndarray:
    step = (np.arange(samples) + 0.5) / samples
    coverage = np.zeros((size, size), np.float64)
    centres = np.arange(size, dtype=np.float64)
    for dy in step:
        ys = (centres + dy)[:, None]
        for dx in step:
            coverage += inside(
                np.broadcast_to((centres + dx)[None, :], (size, size)), np.broadcast_to(ys, (size, size))
            )
    return (coverage / (samples * samples)).astype(np.float32)


def disks_scene(size: int = 512, count: int = 8, seed: int = 5, samples: int = 8) -> AnalyticScene:
    """Disks of radius 17 to 45 texels (scaled with the size), anti-aliased."""
    rng = np.random.default_rng(seed)
    scale = size / 512.0
    disks = [(*rng.uniform(60 * scale, size - 60 * scale, 2), rng.uniform(17, 45) * scale) for _ in range(count)]

    def inside(x, y):
        result = np.zeros(x.shape, bool)
        for cx, cy, r in disks:
            result |= (x - cx) ** 2 + (y - cy) ** 2 < r * r
        return result

    centres = np.arange(size) + 0.5
    cx_grid, cy_grid = np.meshgrid(centres, centres)
    per_disk = np.array([np.hypot(cx_grid - cx, cy_grid - cy) - r for cx, cy, r in disks])
    nearest = per_disk.argmin(axis=0)
    ordered = np.sort(per_disk, axis=0)
    centre_x, centre_y = np.array([d[0] for d in disks])[nearest], np.array([d[1] for d in disks])[nearest]
    normal = np.stack([cx_grid - centre_x, cy_grid - centre_y], axis=-1)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    signed = ordered[0]
    return AnalyticScene(_supersampled(inside, size, samples), signed, normal, (ordered[1] - ordered[0]) < 2.0)


def square_scene(size: int = 512, angle_deg: float = 27.0, samples: int = 8) -> AnalyticScene:
    """One square, 60% of the map wide, rotated by ``angle_deg``, anti-aliased."""
    angle = math.radians(angle_deg)
    cos, sin = math.cos(angle), math.sin(angle)
    cx = cy = size / 2 + 0.37
    half = size * 0.3

    def local(x, y):
        return (x - cx) * cos + (y - cy) * sin, -(x - cx) * sin + (y - cy) * cos

    def inside(x, y):
        lx, ly = local(x, y)
        return (np.abs(lx) < half) & (np.abs(ly) < half)

    centres = np.arange(size) + 0.5
    lx, ly = local(*np.meshgrid(centres, centres))
    qx, qy = np.abs(lx) - half, np.abs(ly) - half
    signed = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
    corner = (qx > 0) & (qy > 0)
    gx = np.where(corner, np.maximum(qx, 0) * np.sign(lx), np.where(qx > qy, np.sign(lx), 0.0))
    gy = np.where(corner, np.maximum(qy, 0) * np.sign(ly), np.where(qx > qy, 0.0, np.sign(ly)))
    length = np.maximum(np.hypot(gx, gy), 1e-12)
    gx, gy = gx / length, gy / length
    normal = np.stack([gx * cos - gy * sin, gx * sin + gy * cos], axis=-1)
    ambiguous = (signed < 0) & (np.abs(qx - qy) < 2.0)  # the inside diagonals
    return AnalyticScene(_supersampled(inside, size, samples), signed, normal, ambiguous)


def angle_error_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit 2-D vectors, in degrees, stable near zero."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.degrees(np.arctan2(np.abs(cross), np.sum(a * b, axis=-1)))
