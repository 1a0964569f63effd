"""Distance transforms for the bake: exact, the paper's 4SED, and sub-pixel (anti-aliased).

Every method answers the same question for every texel: how far is it from the shape, in
texels (0 inside), and how far is an inside texel from the background (for the signed field the
gradient comes from). They differ in what "the shape" is and in accuracy:

- ``exact``: from texel centre to the nearest shape texel's centre, exactly (Felzenszwalb and
  Huttenlocher's separable transform in OpenCV, ``DIST_MASK_PRECISE``; scipy's Maurer transform
  is the reference it is tested against).
- ``4sed``: Danielsson's four-neighbour sequential vector transform, as in the paper: the same
  quantity, approximately (it can overestimate by about a third of a texel).
- ``subpixel``: from texel centre to the anti-aliased outline itself, in the manner of
  Gustavson and Strand's anti-aliased EDT: coverage in (0, 1) places the edge inside its texel.

``tileable`` makes any of them periodic: the image is wrapped round by enough texels that every
distance up to ``max_distance`` sees its nearest shape, copy or not, then cropped.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numba
import numpy as np

from extrutool.baking.extrusion_map import DISTANCE_METHODS as METHODS

#: One worker thread: compiled kernels and OpenCV release the GIL, so the outside and inside
#: transforms of a bake run side by side on a 2-core machine.
_POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="extrutool-distance")


@dataclass(frozen=True)
class Distances:
    """Outside distance (0 inside) and inside distance (0 outside), both float32 texels."""

    outside: np.ndarray
    inside: np.ndarray


def _wrap(image: np.ndarray, pad_rows: int, pad_cols: int) -> np.ndarray:
    return np.pad(image, ((pad_rows, pad_rows), (pad_cols, pad_cols)), mode="wrap")


def _periodic(transform, image: np.ndarray, max_distance: float) -> Distances:
    """Run ``transform`` on ``image`` wrapped round by enough texels, then crop.

    A distance up to ``max_distance`` reaches at most that far, so wrapping by it (plus two
    texels for sub-pixel edges) is exact below the clamp; beyond it, values are clamped anyway.
    """
    height, width = image.shape
    # The nearest copy of any texel lies within half a period along each axis, which caps the
    # pad however large max_distance is.
    reach = math.ceil(min(max_distance, 1e9)) + 2
    pad_rows, pad_cols = min(reach, height // 2 + 2), min(reach, width // 2 + 2)
    result = transform(_wrap(image, pad_rows, pad_cols))
    crop = (slice(pad_rows, pad_rows + height), slice(pad_cols, pad_cols + width))
    return Distances(result.outside[crop].copy(), result.inside[crop].copy())


# ---------------------------------------------------------------------------------------------
# exact


def _exact(mask: np.ndarray) -> Distances:
    shape_u8 = np.ascontiguousarray(mask).view(np.uint8)  # bool is one byte: a free view
    # The inside distance only feeds the gradient, which the renderer reads within a texel or two
    # of the outline; OpenCV's 5x5 chamfer is within 0.1 texel of exact there and four times
    # cheaper than a second exact transform. It runs beside the exact one (OpenCV frees the GIL).
    inside_job = _POOL.submit(cv2.distanceTransform, shape_u8, cv2.DIST_L2, 5)
    outside = cv2.distanceTransform(shape_u8 ^ 1, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    inside = inside_job.result()
    return Distances(_snapped_to_integer_squares(outside), inside.astype(np.float32, copy=False))


#: Below this distance rounding the square of a float32 square root (one ulp off at most) gives
#: back its integer (the error in d² stays under a quarter); beyond, values stay as OpenCV gives
#: them. Distances are clamped far below it anyway (max_distance).
_SNAP_LIMIT = 1024.0


def _snapped_to_integer_squares(distance: np.ndarray) -> np.ndarray:
    """Exact centre-to-centre distances are square roots of integers. OpenCV's final square
    root is vectorised on aligned runs and scalar on the rest, so the same image gave results
    one ulp apart from run to run (by where the allocator put the buffer), and bakes differed
    by a level after quantisation. Rounding d² back to its integer makes them exact and
    repeatable."""
    wide = distance.astype(np.float64)
    snapped = np.sqrt(np.rint(wide * wide))
    return np.where(wide < _SNAP_LIMIT, snapped, wide).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# 4SED (Danielsson 1980), as the paper uses it


@numba.njit(cache=True, nogil=True)
def _danielsson_4sed(seeds: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    height, width = seeds.shape
    big = 1 << 20
    dx = np.empty((height, width), np.int32)
    dy = np.empty((height, width), np.int32)
    for y in range(height):
        for x in range(width):
            if seeds[y, x]:
                dx[y, x] = 0
                dy[y, x] = 0
            else:
                dx[y, x] = big
                dy[y, x] = big

    def better(x: int, y: int, cx: int, cy: int) -> None:
        old = dx[y, x] * dx[y, x] + dy[y, x] * dy[y, x]
        new = cx * cx + cy * cy
        if new < old:
            dx[y, x] = cx
            dy[y, x] = cy

    # Forward: each row from the one above, then left-to-right and right-to-left.
    for y in range(height):
        if y > 0:
            for x in range(width):
                if dy[y - 1, x] < big:
                    better(x, y, dx[y - 1, x], dy[y - 1, x] + 1)
        for x in range(1, width):
            if dx[y, x - 1] < big:
                better(x, y, dx[y, x - 1] + 1, dy[y, x - 1])
        for x in range(width - 2, -1, -1):
            if dx[y, x + 1] < big:
                better(x, y, dx[y, x + 1] + 1, dy[y, x + 1])
    # Backward: each row from the one below, then right-to-left and left-to-right.
    for y in range(height - 1, -1, -1):
        if y < height - 1:
            for x in range(width):
                if dy[y + 1, x] < big:
                    better(x, y, dx[y + 1, x], dy[y + 1, x] + 1)
        for x in range(width - 2, -1, -1):
            if dx[y, x + 1] < big:
                better(x, y, dx[y, x + 1] + 1, dy[y, x + 1])
        for x in range(1, width):
            if dx[y, x - 1] < big:
                better(x, y, dx[y, x - 1] + 1, dy[y, x - 1])
    out = np.empty((height, width), np.float32)
    for y in range(height):
        for x in range(width):
            if dx[y, x] >= big:
                out[y, x] = 1e9
            else:
                out[y, x] = math.sqrt(float(dx[y, x] * dx[y, x] + dy[y, x] * dy[y, x]))
    return out


def _both(kernel, outside_input: np.ndarray, inside_input: np.ndarray) -> Distances:
    """Run a compiled (GIL-free) kernel on both fields at once, one per core."""
    outside = _POOL.submit(kernel, outside_input)
    inside = kernel(inside_input)
    return Distances(outside.result(), inside)


def _4sed(mask: np.ndarray) -> Distances:
    return _both(_danielsson_4sed, np.ascontiguousarray(mask), np.ascontiguousarray(~mask))


# ---------------------------------------------------------------------------------------------
# sub-pixel (anti-aliased), after Gustavson and Strand (2011)


@numba.njit(cache=True, nogil=True, inline="always")
def _edge_offset(gx: float, gy: float, a: float) -> float:  # pragma: no cover - compiled
    """Distance from a texel's centre to a straight edge of coverage ``a`` with normal (gx, gy).

    Gustavson and Strand's closed form: linear in the middle, a square-root law where the
    edge only clips a corner of the texel. Positive when the centre is outside.
    """
    if gx == 0.0 or gy == 0.0:
        return 0.5 - a
    length = math.sqrt(gx * gx + gy * gy)
    gx = abs(gx / length)
    gy = abs(gy / length)
    if gx < gy:
        gx, gy = gy, gx
    a1 = 0.5 * gy / gx
    if a < a1:
        return 0.5 * (gx + gy) - math.sqrt(2.0 * gx * gy * a)
    if a < 1.0 - a1:
        return (0.5 - a) * gx
    return -0.5 * (gx + gy) + math.sqrt(2.0 * gx * gy * (1.0 - a))


@numba.njit(cache=True, nogil=True)
def _antialiased_distance(coverage: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Signed-at-the-edge distance to the outline of a box-filtered coverage image.

    Every texel keeps the offset (ox, oy) to its nearest seed (a texel with coverage > 0); the
    metric is |offset| + the seed's edge offset seen along that direction. Two 8-neighbour
    sweeps (forward and backward, each with a return pass along the row) propagate seeds.
    """
    height, width = coverage.shape
    big = 1 << 20
    ox = np.empty((height, width), np.int32)
    oy = np.empty((height, width), np.int32)
    dist = np.empty((height, width), np.float32)
    gxs = np.zeros((height, width), np.float32)
    gys = np.zeros((height, width), np.float32)
    # Edge normals from the coverage (Gustavson's 3x3 filter, weights 1, sqrt 2, 1).
    r2 = math.sqrt(2.0)
    for y in range(height):
        for x in range(width):
            a = coverage[y, x]
            if 0.0 < a < 1.0 and 0 < y < height - 1 and 0 < x < width - 1:
                gx = (
                    -coverage[y - 1, x - 1]
                    - r2 * coverage[y, x - 1]
                    - coverage[y + 1, x - 1]
                    + coverage[y - 1, x + 1]
                    + r2 * coverage[y, x + 1]
                    + coverage[y + 1, x + 1]
                )
                gy = (
                    -coverage[y - 1, x - 1]
                    - r2 * coverage[y - 1, x]
                    - coverage[y - 1, x + 1]
                    + coverage[y + 1, x - 1]
                    + r2 * coverage[y + 1, x]
                    + coverage[y + 1, x + 1]
                )
                length = math.sqrt(gx * gx + gy * gy)
                if length > 0.0:
                    gxs[y, x] = gx / length
                    gys[y, x] = gy / length
    for y in range(height):
        for x in range(width):
            a = coverage[y, x]
            ox[y, x] = 0
            oy[y, x] = 0
            if a <= 0.0:
                dist[y, x] = 1e9
                ox[y, x] = big
            elif a < 1.0:
                dist[y, x] = _edge_offset(gxs[y, x], gys[y, x], a)
            else:
                dist[y, x] = 0.0

    # An edge offset is at least -sqrt(2)/2, so a seed at integer distance di >= 1 can only
    # improve on a texel whose distance exceeds di - HALF_DIAGONAL; the checks below skip the
    # exact metric whenever it cannot win (most texels share their neighbour's seed).
    half_diagonal = 0.7072

    def relax(x: int, y: int, nx: int, ny: int) -> None:
        if ox[ny, nx] >= big or dist[y, x] <= 1.0 - half_diagonal:
            return
        cx = ox[ny, nx] + (nx - x)
        cy = oy[ny, nx] + (ny - y)
        if cx == ox[y, x] and cy == oy[y, x]:
            return
        di = math.sqrt(float(cx * cx + cy * cy))
        if di - half_diagonal >= dist[y, x]:
            return
        a = coverage[y + cy, x + cx]  # the seed texel
        candidate = di + _edge_offset(float(cx), float(cy), a)
        if candidate < dist[y, x] - 1e-5:
            dist[y, x] = candidate
            ox[y, x] = cx
            oy[y, x] = cy

    for y in range(height):
        for x in range(width):
            if x > 0:
                relax(x, y, x - 1, y)
            if y > 0:
                relax(x, y, x, y - 1)
                if x > 0:
                    relax(x, y, x - 1, y - 1)
                if x < width - 1:
                    relax(x, y, x + 1, y - 1)
        for x in range(width - 2, -1, -1):
            relax(x, y, x + 1, y)
    for y in range(height - 1, -1, -1):
        for x in range(width - 1, -1, -1):
            if x < width - 1:
                relax(x, y, x + 1, y)
            if y < height - 1:
                relax(x, y, x, y + 1)
                if x < width - 1:
                    relax(x, y, x + 1, y + 1)
                if x > 0:
                    relax(x, y, x - 1, y + 1)
        for x in range(1, width):
            relax(x, y, x - 1, y)
    return dist


def _subpixel(coverage: np.ndarray) -> Distances:
    coverage = np.ascontiguousarray(np.clip(coverage, 0.0, 1.0), np.float32)
    both = _both(_antialiased_distance, coverage, np.ascontiguousarray(1.0 - coverage))
    return Distances(np.maximum(both.outside, 0.0), np.maximum(both.inside, 0.0))


def distances(
    coverage: np.ndarray, mask: np.ndarray, method: str, *, tileable: bool = False, max_distance: float = 64.0
) -> Distances:
    """Outside and inside distances of a shape, by ``method`` (one of :data:`METHODS`).

    ``mask`` is the binary shape; ``coverage`` its grey-level coverage in [0, 1] (the same mask
    as floats for binary input), which only the sub-pixel method reads.
    """
    if not mask.any():
        raise ValueError("the shape is empty: there is nothing to measure distances to")
    if method == "exact":
        transform, image = _exact, mask
    elif method == "4sed":
        transform, image = _4sed, mask
    elif method == "subpixel":
        transform, image = _subpixel, coverage
    else:
        raise ValueError(f"unknown distance method {method!r}; choose one of {', '.join(METHODS)}")
    if tileable:
        return _periodic(transform, image, max_distance)
    return transform(image)
