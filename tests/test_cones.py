"""The relaxed cone map (relaxed cone stepping) against its definition, by brute force."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from extrutool.baking.cones import relaxed_cone_ratios


def _far_side(mask: np.ndarray, row: int, col: int, limit: float) -> float:
    """The least, over 1440 directions sampled every 0.02 texel, distance from the texel centre
    to the far side of the first shape texel run met (``limit`` where none is)."""
    rows, cols = mask.shape
    angles = np.linspace(0.0, 2 * math.pi, 1440, endpoint=False)[:, None]
    t = np.arange(1, int(limit / 0.02)) * 0.02
    i = np.floor(col + 0.5 + t * np.cos(angles)).astype(int)
    j = np.floor(row + 0.5 + t * np.sin(angles)).astype(int)
    inside_map = (i >= 0) & (i < cols) & (j >= 0) & (j < rows)
    solid = np.zeros(i.shape, bool)
    solid[inside_map] = mask[j[inside_map], i[inside_map]]
    entered = np.maximum.accumulate(solid, axis=1)
    left = entered & ~solid  # out of the first run met (or a later gap: the first such is the far side)
    has = left.any(axis=1)
    far = np.where(has, t[np.argmax(left, axis=1)], limit)
    return float(far.min())


def test_relaxed_cones_are_safe_and_wider_than_the_empty_ones():
    rng = np.random.default_rng(3)
    mask = np.zeros((24, 24), bool)
    mask[6:18, 10:13] = True  # a bar 3 texels wide
    mask[rng.integers(0, 24, 6), rng.integers(0, 24, 6)] = True  # single texels
    relaxed = relaxed_cone_ratios(mask, 16.0)
    empty = ndimage.distance_transform_edt(~mask)  # centre to centre: the conservative cone
    assert (relaxed[mask] == 0).all()
    floor = np.argwhere(~mask)
    for row, col in floor[rng.choice(len(floor), 60, replace=False)]:
        truth = _far_side(mask, row, col, 16.0)
        # As the march uses it from the texel's centre (narrowed by the half-diagonal, as the
        # centre-to-centre distances are), never past the first prism's far side.
        assert relaxed[row, col] - 0.7071 <= truth + 1e-6, (row, col)
    assert (relaxed[~mask] >= np.minimum(empty[~mask], 16.0) - 1e-5).all()  # the empty cone is relaxed too
    # Beside the bar, the relaxed cone reaches across it: wider than the empty cone.
    assert relaxed[12, 5] > empty[12, 5] + 0.5
    assert (relaxed - empty)[~mask].mean() > 0.05  # little on average: convex corners cap it
