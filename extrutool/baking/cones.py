"""Cone maps for the comparison techniques, baked from a shape (full-depth prisms).

Cone step mapping's cone over a floor texel is the widest cone standing on it that holds none of
the solid: over full-depth prisms its radius at the top is the distance to the shape, so the
extrusion map's B channel is that cone map already. Relaxed cone stepping (Policarpo and
Oliveira 2007) lets the cone hold solid as long as every ray leaving its apex inside it crosses
the surface at most once: a ray that meets a prism at distance d and would leave it again
through the far wall at d + w must not do so inside the cone, so the relaxed radius is the
smallest, over directions, distance to the far side of the first prism met.
"""

from __future__ import annotations

import math

import numba
import numpy as np

RELAXED_DIRECTIONS = 32
_BAKED: dict[tuple, np.ndarray] = {}  # the last few bakes, by the shape's bytes (renderers come and go)
_STEP = 0.5  # texels along each direction


def relaxed_cone_ratios(shape: np.ndarray, max_texels: float, directions: int = RELAXED_DIRECTIONS) -> np.ndarray:
    """Relaxed cone ratio of every texel, in texels (radius at the top) per unit of depth; 0 in
    the shape.

    Directions are sampled (``directions`` of them, every half texel). What falls between the
    samples is bounded two ways: a ray grazing a convex corner of the outline leaves the shape as
    soon as it enters, so no relaxed cone reaches past the nearest convex corner (its distance
    caps the result, found exactly with a k-d tree); and each result is narrowed by a texel's
    half-diagonal and a step. It is never narrower than the empty cone (the distance to the
    shape), which is relaxed too.
    """
    import hashlib

    mask = np.ascontiguousarray(shape, np.bool_)
    key = (hashlib.blake2b(mask.tobytes(), digest_size=16).digest(), mask.shape, float(max_texels), int(directions))
    if key not in _BAKED:
        if len(_BAKED) >= 8:
            _BAKED.pop(next(iter(_BAKED)))
        _BAKED[key] = _relaxed_cones(mask, float(max_texels), int(directions))
    return _BAKED[key].copy()


def _relaxed_cones(mask: np.ndarray, max_texels: float, directions: int) -> np.ndarray:
    from scipy import ndimage
    from scipy.spatial import cKDTree

    sampled = _relaxed(mask, float(max_texels), int(directions))
    padded = np.pad(mask, 1).astype(np.int8)
    # Texel corner (i, j) touches texels (i-1..i, j-1..j); exactly one shape texel: a convex corner.
    around = padded[:-1, :-1] + padded[1:, :-1] + padded[:-1, 1:] + padded[1:, 1:]
    corners = np.argwhere(around == 1)[:, ::-1].astype(np.float64)  # (x, y) corner points
    if len(corners):
        rows, cols = mask.shape
        centres = np.stack(np.meshgrid(np.arange(cols) + 0.5, np.arange(rows) + 0.5), -1).reshape(-1, 2)
        nearest, _ = cKDTree(corners).query(centres, distance_upper_bound=max_texels + 2.0)
        cap = np.minimum(nearest, max_texels).reshape(rows, cols) - 0.7071 - _STEP
        sampled = np.where(mask, 0.0, np.minimum(sampled, np.maximum(cap, 0.0)))
    # An empty cone is trivially a relaxed one: never narrower than the distance to the shape
    # (centre to centre, as the map's B channel holds it; the march narrows both alike).
    empty = (
        np.minimum(ndimage.distance_transform_edt(~mask), max_texels) if mask.any() else np.full(mask.shape, max_texels)
    )
    return np.where(mask, 0.0, np.maximum(sampled, empty)).astype(np.float32)


@numba.njit(cache=True, parallel=True)
def _relaxed(shape: np.ndarray, max_texels: float, directions: int) -> np.ndarray:
    rows, cols = shape.shape
    out = np.zeros((rows, cols), np.float32)
    steps = int(max_texels / _STEP) + 1
    for row in numba.prange(rows):
        for col in range(cols):
            if shape[row, col]:
                continue
            best = max_texels
            for k in range(directions):
                angle = 2.0 * math.pi * k / directions
                dx, dy = math.cos(angle), math.sin(angle)
                inside = False
                far = max_texels
                for n in range(1, steps + 1):
                    t = n * _STEP
                    if t >= best:
                        break  # cannot narrow the cone any further
                    x, y = col + 0.5 + t * dx, row + 0.5 + t * dy
                    i, j = math.floor(x), math.floor(y)
                    solid = 0 <= i < cols and 0 <= j < rows and shape[j, i]
                    if solid:
                        inside = True
                    elif inside:
                        far = t  # out of the first prism met, on its far side
                        break
                if far < best:
                    best = far
            out[row, col] = max(best - 0.7071 - _STEP, 0.0)  # between sampled directions and steps
    return out
