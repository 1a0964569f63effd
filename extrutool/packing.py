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


@numba.njit(parallel=True, cache=True)
def padded(field: np.ndarray, pad: int, periodic: bool) -> np.ndarray:  # pragma: no cover
    """``field`` grown by ``pad`` texels on every side, for a blur that must see past the edge.

    Periodic maps wrap round. Others continue *linearly* (odd reflection, 2 f(edge) - f(inside)):
    a replicated or mirrored border would flatten the field there and tilt the gradient of the
    outermost texels by tens of degrees.
    """
    height, width = field.shape
    out = np.empty((height + 2 * pad, width + 2 * pad), np.float32)
    for row in numba.prange(height + 2 * pad):
        y = np.int64(row) - pad
        for column in range(width + 2 * pad):
            x = np.int64(column) - pad
            if periodic:
                out[row, column] = field[y % height, x % width]
                continue
            inner_y, inner_x = min(max(y, 0), height - 1), min(max(x, 0), width - 1)
            mirror_y = min(max(2 * inner_y - y, 0), height - 1)
            mirror_x = min(max(2 * inner_x - x, 0), width - 1)
            value = field[inner_y, inner_x]
            if y != inner_y:
                value += field[inner_y, inner_x] - field[mirror_y, inner_x]
            if x != inner_x:
                value += field[inner_y, inner_x] - field[inner_y, mirror_x]
            out[row, column] = value
    return out


@numba.njit(cache=True, inline="always")
def _at(field: np.ndarray, y: int, x: int, periodic: bool) -> float:  # pragma: no cover
    height, width = field.shape
    if periodic:
        return field[y % height, x % width]
    return field[min(max(y, 0), height - 1), min(max(x, 0), width - 1)]


@numba.njit(cache=True, inline="always")
def _border_difference(field: np.ndarray, y: int, x: int, dy: int, dx: int) -> float:  # pragma: no cover
    """Central difference, or a full one-sided one at the image's edge (half of it would halve
    that component and tilt the direction)."""
    height, width = field.shape
    before_y, before_x, after_y, after_x = y - dy, x - dx, y + dy, x + dx
    has_before = before_y >= 0 and before_x >= 0
    has_after = after_y < height and after_x < width
    if has_before and has_after:
        return 0.5 * (field[after_y, after_x] - field[before_y, before_x])
    if has_after:
        return field[after_y, after_x] - field[y, x]
    if has_before:
        return field[y, x] - field[before_y, before_x]
    return 0.0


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
            elif periodic:
                gx = 0.5 * (_at(smooth, y, x + 1, True) - _at(smooth, y, x - 1, True))
                gy = 0.5 * (_at(smooth, y + 1, x, True) - _at(smooth, y - 1, x, True))
            else:
                gx = _border_difference(smooth, y, x, 0, 1)
                gy = _border_difference(smooth, y, x, 1, 0)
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
            for k in range(2):
                level = gradient[y, x, k] * half_top + half_top + np.float32(0.5)
                out[y, x, k] = np.int64(min(max(level, np.float32(0.0)), np.float32(top)))
            # Truncation of a non-negative value is floor: never above the true distance.
            out[y, x, 2] = np.int64(min(max(float(distance[y, x]) * scale, 0.0), top))
            out[y, x, 3] = top if shape[y, x] else 0
