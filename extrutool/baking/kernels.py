"""Compiled inner loops of the bake: signed field, padding, unit gradient and RGBA packing.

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
def _continued(field: np.ndarray, y: int, x: int, periodic: bool) -> float:  # pragma: no cover
    height, width = field.shape
    if periodic:
        return field[y % height, x % width]
    inner_y, inner_x = min(max(y, 0), height - 1), min(max(x, 0), width - 1)
    value = field[inner_y, inner_x]
    if y != inner_y:
        value += value - field[min(max(2 * inner_y - y, 0), height - 1), inner_x]
    if x != inner_x:
        value += field[inner_y, inner_x] - field[inner_y, min(max(2 * inner_x - x, 0), width - 1)]
    return value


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
        if 0 <= y < height:
            for x in range(width):
                out[row, x + pad] = field[y, x]
            for k in range(pad):
                out[row, k] = _continued(field, y, k - pad, periodic)
                out[row, width + pad + k] = _continued(field, y, width + k, periodic)
        else:
            for column in range(width + 2 * pad):
                out[row, column] = _continued(field, y, np.int64(column) - pad, periodic)
    return out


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


@numba.njit(parallel=True, cache=True)
def unit_gradient(smooth: np.ndarray, raw: np.ndarray, periodic: bool, offset: int) -> np.ndarray:  # pragma: no cover
    """Unit gradient (d/du, d/dv) by central differences of ``smooth``, which is ``raw``'s blur
    grown by ``offset`` >= 1 texels on every side (see :func:`padded`), so the image's own
    border texels need no special case.

    Where the differences vanish (a ridge one texel wide), Scharr's stencil on ``raw`` decides;
    where even that is flat (no wall near, so nothing reads it), the vector is (1, 0).
    """
    height, width = raw.shape
    out = np.empty((height, width, 2), np.float32)
    for row in numba.prange(height):
        y = np.int64(row)  # prange indices may be unsigned; y - 1 must stay an integer
        sy = y + offset
        for x in range(width):
            sx = x + offset
            gx = 0.5 * (smooth[sy, sx + 1] - smooth[sy, sx - 1])
            gy = 0.5 * (smooth[sy + 1, sx] - smooth[sy - 1, sx])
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
            # Truncation of a non-negative value is floor: never above the true distance. The
            # relative 1e-6 absorbs float32 rounding of the distance itself (a sqrt may round up
            # by half an ulp); distances at the clamp keep the top level.
            d = float(distance[y, x])
            out[y, x, 2] = top if d >= max_distance else np.int64(max(d * scale * (1.0 - 1e-6), 0.0))
            out[y, x, 3] = top if shape[y, x] else 0
