"""Bake: distances against brute force, conservative storage, unit gradients, hard cases."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import extrutool
from extrutool.baking.bake import ExtrutoolWarning, shape_mask
from extrutool.core.errors import InputError


def brute_force_distance(mask: np.ndarray) -> np.ndarray:
    """Distance from every texel centre to the nearest shape texel centre, by exhaustion."""
    rows, cols = np.nonzero(mask)
    grid_r, grid_c = np.indices(mask.shape)
    d2 = (grid_r[..., None] - rows) ** 2 + (grid_c[..., None] - cols) ** 2
    return np.sqrt(d2.min(axis=-1))


@settings(max_examples=60, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 24), st.integers(1, 24))).filter(lambda m: m.any()))
def test_distance_is_exact_and_gradient_unit_on_random_masks(mask):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrutoolWarning)
        emap = extrutool.bake(mask, max_distance=8.0)
    truth = np.minimum(brute_force_distance(mask), 8.0)
    np.testing.assert_allclose(emap.distance, truth, atol=1e-5)
    assert np.isfinite(emap.gradient).all()
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0, atol=1e-5)
    # Stored at 8 and 16 bits, the distance never exceeds the truth and is within one level.
    for bits in (8, 16):
        top = (1 << bits) - 1
        stored = emap.to_rgba(bits)[..., 2].astype(np.float64) * 8.0 / top
        assert (stored <= truth + 1e-9).all()
        assert (stored >= truth - 8.0 / top - 1e-9).all()


def test_gradient_follows_a_disk_outline():
    size, centre, radius = 256, (120.3, 131.7), 70.0
    rows, cols = np.indices((size, size)) + 0.5
    mask = (cols - centre[0]) ** 2 + (rows - centre[1]) ** 2 < radius**2
    emap = extrutool.bake(mask)
    r = np.hypot(cols - centre[0], rows - centre[1])
    band = np.abs(r - radius) < 2.0  # where the renderer reads it: at the walls
    analytic = np.stack([(cols - centre[0]) / r, (rows - centre[1]) / r], axis=-1)
    error = np.degrees(np.arccos(np.clip(np.sum(emap.gradient * analytic, axis=-1), -1, 1)))[band]
    assert error.mean() < 3.0 and error.max() < 15.0, (error.mean(), error.max())


def test_gradient_is_unit_and_outward_at_borders_and_medial_axis():
    mask = np.zeros((9, 16), bool)
    mask[:, :3] = True  # touches three borders
    mask[4, 6:14] = True  # a hair-thin line: its medial axis is the line itself
    emap = extrutool.bake(mask)
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0, atol=1e-5)
    assert (emap.gradient[:, 3:5, 0] > 0.5).all()  # right of the left block: points right (+u)
    assert emap.gradient[2, 10, 1] < -0.5 and emap.gradient[6, 10, 1] > 0.5  # away from the line


def test_empty_shape_is_an_error():
    with pytest.raises(InputError, match="empty"):
        extrutool.bake(np.zeros((8, 8), bool))


def test_full_shape_warns_and_gives_a_valid_map():
    with pytest.warns(ExtrutoolWarning, match="every pixel is shape"):
        emap = extrutool.bake(np.ones((4, 6), bool))
    assert (emap.distance == 0).all()
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0)


@pytest.mark.parametrize("shape", [(1, 1), (1, 2), (2, 1), (1, 7), (7, 1)])
def test_tiny_images(shape):
    mask = np.zeros(shape, bool)
    mask[0, 0] = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrutoolWarning)
        emap = extrutool.bake(mask)
    np.testing.assert_allclose(emap.distance, brute_force_distance(mask))
    assert np.isfinite(emap.to_rgba(32)).all()
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0, atol=1e-5)


def test_shape_mask_uses_alpha_when_it_varies_else_luminance():
    grey = np.array([[0.2, 0.6]], np.float32)
    assert shape_mask(grey).tolist() == [[False, True]]
    rgba = np.zeros((1, 2, 4), np.float32)
    rgba[..., 3] = [1.0, 0.0]  # opaque black is shape; transparent is not
    assert shape_mask(rgba).tolist() == [[True, False]]
    rgba[..., 3] = 1.0  # constant alpha: luminance decides
    rgba[0, 1, :3] = 1.0
    assert shape_mask(rgba).tolist() == [[False, True]]
    assert shape_mask(np.array([[0.5]])).tolist() == [[False]]  # "above" the threshold


def test_non_square_map_keeps_its_size():
    mask = np.zeros((16, 64), bool)
    mask[8, 32] = True
    emap = extrutool.bake(mask)
    assert emap.size == (64, 16)
    assert math.isclose(emap.distance[8, 40], 8.0)


def test_16_bit_levels_never_exceed_float64_truth_at_long_range():
    """float32 square roots may round up by half an ulp; at 16 bits and max distance 100 that
    used to cross a level (offset (31, 49), for one)."""
    mask = np.zeros((140, 140), bool)
    mask[3, 3] = True
    mask[100, 120] = True
    emap = extrutool.bake(mask, max_distance=100.0)
    truth = np.minimum(brute_force_distance(mask), 100.0)
    stored = emap.to_rgba(16)[..., 2].astype(np.float64) * 100.0 / 65535.0
    assert (stored <= truth).all()
    assert (stored >= truth - 100.0 / 65535.0 * 1.1).all()  # floor, less the 1e-6 guard


def test_replacing_parameters_of_a_loaded_map_repacks_it(tmp_path):
    from dataclasses import replace

    mask = np.zeros((16, 16), bool)
    mask[4:8, 4:8] = True
    path = tmp_path / "map.png"
    extrutool.save_map(extrutool.bake(mask, max_distance=64.0), path)
    loaded = extrutool.load_map(path)
    rescaled = replace(loaded, max_distance=16.0)
    assert rescaled.stored_rgba is None
    assert (rescaled.to_rgba(8)[..., 2] >= loaded.to_rgba(8)[..., 2]).all()  # same distances, finer scale
    assert (rescaled.to_rgba(8)[..., 2] > loaded.to_rgba(8)[..., 2]).any()
