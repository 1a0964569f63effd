"""Compiled inner loops of the bake: signed field, unit gradient and RGBA packing.

Each is one pass over the map, parallel over rows (numba ``prange``), so a 1024 x 1024 bake
spends its time in the distance transform rather than in numpy temporaries. Compiled code is
cached on disk after the first run.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(parallel=True, cache=True)
def signed_field(
    outside: np.ndarray, inside: np.ndarray, mask: np.ndarray, shift: float, clamp: float
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """``outside - shift`` outside the shape, ``shift - inside`` inside it (float32); and, in the
    same pass, the outside distance clamped to ``clamp`` (what the map stores)."""
    height, width = outside.shape
    signed = np.empty((height, width), np.float32)
    clamped = np.empty((height, width), np.float32)
    limit = np.float32(clamp)
    for y in numba.prange(height):
        for x in range(width):
            distance = outside[y, x]
            if mask[y, x]:
                signed[y, x] = shift - inside[y, x]
            else:
                signed[y, x] = distance - shift
            clamped[y, x] = min(distance, limit)
    return signed, clamped


@numba.njit(cache=True, inline="always")
def _at(field: np.ndarray, y: int, x: int, periodic: bool) -> float:  # pragma: no cover
    height, width = field.shape
    if periodic:
        return field[y % height, x % width]
    return field[min(max(y, 0), height - 1), min(max(x, 0), width - 1)]


@numba.njit(cache=True, inline="always")
def _scharr(raw: np.ndarray, y: int, x: int, periodic: bool) -> tuple[float, float]:  # pragma: no cover
    a = _at(raw, y - 1, x - 1, periodic)
    b = _at(raw, y - 1, x, periodic)
    c = _at(raw, y - 1, x + 1, periodic)
    d = _at(raw, y, x - 1, periodic)
    f = _at(raw, y, x + 1, periodic)
    g = _at(raw, y + 1, x - 1, periodic)
    h = _at(raw, y + 1, x, periodic)
    i = _at(raw, y + 1, x + 1, periodic)
    return 3.0 * (c - a + i - g) + 10.0 * (f - d), 3.0 * (g - a + i - c) + 10.0 * (h - b)


@numba.njit(cache=True, inline="always")
def _store(
    out: np.ndarray, raw: np.ndarray, y: int, x: int, gx: float, gy: float, periodic: bool
) -> None:  # pragma: no cover
    length = math.sqrt(gx * gx + gy * gy)
    if length < 1e-3:  # a ridge one texel wide: Scharr's wider stencil on the raw field decides
        gx, gy = _scharr(raw, y, x, periodic)
        length = math.sqrt(gx * gx + gy * gy)
        if length < 1e-6:  # flat: no wall near, nothing reads it
            gx, gy, length = 1.0, 0.0, 1.0
    out[y, x, 0] = gx / length
    out[y, x, 1] = gy / length


@numba.njit(parallel=True, cache=True, fastmath=True)
def unit_gradient(smooth: np.ndarray, raw: np.ndarray, periodic: bool) -> np.ndarray:  # pragma: no cover
    """Unit gradient (d/du, d/dv) of ``smooth`` by central differences.

    Where it vanishes (a ridge one texel wide), Scharr's stencil on ``raw`` decides; where even
    that is flat (no wall near, so nothing reads it), the vector is (1, 0). Borders replicate,
    or wrap when ``periodic``; interior texels take a fast path without index checks.
    """
    height, width = smooth.shape
    out = np.empty((height, width, 2), np.float32)
    for row in numba.prange(height):
        y = np.int64(row)  # prange indices may be unsigned; y - 1 must stay an integer
        interior_row = 0 < y < height - 1
        for x in range(width):
            if interior_row and 0 < x < width - 1:
                gx = 0.5 * (smooth[y, x + 1] - smooth[y, x - 1])
                gy = 0.5 * (smooth[y + 1, x] - smooth[y - 1, x])
            else:
                gx = 0.5 * (_at(smooth, y, x + 1, periodic) - _at(smooth, y, x - 1, periodic))
                gy = 0.5 * (_at(smooth, y + 1, x, periodic) - _at(smooth, y - 1, x, periodic))
            _store(out, raw, y, x, gx, gy, periodic)
    return out


@numba.njit(parallel=True, cache=True)
def pack(
    distance: np.ndarray, gradient: np.ndarray, shape: np.ndarray, max_distance: float, out: np.ndarray
) -> None:  # pragma: no cover
    """Fill ``out`` (H x W x 4, uint8 or uint16) with the paper's layout.

    R, G: the gradient remapped to [0, top], rounded to nearest. B: distance / max_distance
    clamped to 1, rounded *down* (in float64, so never above the true value). A: the shape.
    """
    height, width = shape.shape
    top = float(np.iinfo(out.dtype).max)
    half_top = np.float32(0.5 * top)
    scale = top / max_distance
    for y in numba.prange(height):
        for x in range(width):
            # gx, gy are unit components: (g + 1) / 2 * top + 1/2 lies in [1/2, top + 1/2].
            out[y, x, 0] = np.int64(gradient[y, x, 0] * half_top + half_top + np.float32(0.5))
            out[y, x, 1] = np.int64(gradient[y, x, 1] * half_top + half_top + np.float32(0.5))
            out[y, x, 2] = np.int64(min(float(distance[y, x]) * scale, top))  # truncation: floor
            out[y, x, 3] = top if shape[y, x] else 0
