"""Distance methods against the truth: scipy's exact EDT, brute force, analytic outlines."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import ndimage

import extrutool
from extrutool.bake import ExtrutoolWarning
from extrutool.bench import scenes
from extrutool.distance import distances
from extrutool.extrusion_map import DISTANCE_SLACK

from .test_bake import brute_force_distance

random_masks = arrays(bool, st.tuples(st.integers(1, 20), st.integers(1, 20))).filter(lambda m: m.any())


@pytest.mark.parametrize("scene", ["text", "shapes"])
def test_exact_matches_scipy(scene):
    mask = scenes.text_mask(256) if scene == "text" else scenes.shapes_mask(256)
    result = distances(mask.astype(np.float32), mask, "exact")
    np.testing.assert_allclose(result.outside, ndimage.distance_transform_edt(~mask), atol=1e-3)


@settings(max_examples=60, deadline=None)
@given(random_masks)
def test_4sed_never_underestimates_and_stays_within_its_slack(mask):
    truth = brute_force_distance(mask)
    result = distances(mask.astype(np.float32), mask, "4sed").outside
    assert (result >= truth - 1e-5).all()
    assert (result <= truth + DISTANCE_SLACK["4sed"]).all()


def test_4sed_is_really_danielssons_approximation():
    """On curved shapes, 4SED's known failures appear (and stay within its slack)."""
    mask = scenes.shapes_mask(512)
    error = distances(mask.astype(np.float32), mask, "4sed").outside - ndimage.distance_transform_edt(~mask)
    assert 0.05 < error.max() <= DISTANCE_SLACK["4sed"]


def test_subpixel_distance_on_antialiased_disks():
    scene = scenes.disks_scene(512)
    mask = scene.coverage > 0.5
    outside = distances(scene.coverage, mask, "subpixel").outside
    measured = scene.signed_distance > 1.0
    error = (outside - scene.signed_distance)[measured]
    assert np.abs(error).mean() <= 0.05, np.abs(error).mean()  # the pixel-centre EDT: about 0.2
    assert error.max() <= DISTANCE_SLACK["subpixel"]
    centre_error = (distances(scene.coverage, mask, "exact").outside - scene.signed_distance)[measured]
    assert np.abs(centre_error).mean() > 4 * np.abs(error).mean()


def test_auto_picks_subpixel_for_grey_edges_and_exact_for_binary():
    scene = scenes.disks_scene(256)
    assert extrutool.bake(scene.coverage).distance_method == "subpixel"
    assert extrutool.bake(scene.coverage > 0.5).distance_method == "exact"
    assert extrutool.bake(scene.coverage, method="exact").distance_method == "exact"


@pytest.mark.parametrize(
    ("method", "mean_limit", "p99_limit"), [("exact", 4.0, 10.0), ("4sed", 4.0, 10.0), ("subpixel", 1.0, 4.0)]
)
@pytest.mark.parametrize("scene_name", ["disks", "square-8", "square-27"])
def test_gradient_follows_analytic_normals(method, mean_limit, p99_limit, scene_name):
    if scene_name == "disks":
        scene = scenes.disks_scene(512)
    else:
        scene = scenes.square_scene(512, float(scene_name.split("-")[1]))
    coverage = scene.coverage if method == "subpixel" else (scene.coverage > 0.5).astype(np.float32)
    emap = extrutool.bake(coverage, method=method)
    near_walls = (np.abs(scene.signed_distance) < 2.0) & ~scene.ambiguous
    error = scenes.angle_error_deg(emap.gradient, scene.normal)[near_walls]
    assert error.mean() <= mean_limit and np.percentile(error, 99) <= p99_limit, (
        error.mean(),
        np.percentile(error, 99),
    )


@pytest.mark.parametrize("method", ["exact", "4sed", "subpixel"])
def test_tileable_matches_a_three_by_three_tiling(method):
    mask = np.zeros((48, 80), bool)
    mask[2:9, 70:79] = True  # near the right edge: its nearest copies lie across the wrap
    mask[40:46, 3:12] = True
    coverage = mask.astype(np.float32)
    periodic = distances(coverage, mask, method, tileable=True, max_distance=64.0).outside
    tiled = distances(np.tile(coverage, (3, 3)), np.tile(mask, (3, 3)), method).outside[48:96, 80:160]
    limit = 1e-4 if method == "exact" else DISTANCE_SLACK[method]
    assert np.abs(np.minimum(periodic, 64) - np.minimum(tiled, 64)).max() <= limit
    plain = distances(coverage, mask, method).outside
    assert (plain - periodic).max() > 10  # the wrap really matters here


def test_tileable_map_gradient_is_seamless():
    mask = np.zeros((64, 64), bool)
    mask[20:40, 58:64] = True
    mask[20:40, 0:6] = True  # one bar, split by the wrap
    emap = extrutool.bake(mask, tileable=True)
    rolled = extrutool.bake(np.roll(mask, 32, axis=1), tileable=True)
    np.testing.assert_allclose(np.roll(emap.gradient, 32, axis=1), rolled.gradient, atol=1e-5)
    np.testing.assert_allclose(np.roll(emap.distance, 32, axis=1), rolled.distance, atol=1e-4)
    assert emap.tileable


@pytest.mark.parametrize("method", ["exact", "4sed", "subpixel"])
@settings(max_examples=25, deadline=None)
@given(mask=random_masks)
def test_every_method_gives_finite_unit_maps_on_random_masks(method, mask):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrutoolWarning)
        emap = extrutool.bake(mask, method=method)
    assert np.isfinite(emap.distance).all() and (emap.distance >= 0).all()
    assert (emap.distance[mask] == 0).all()
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0, atol=1e-5)


@pytest.mark.parametrize("method", ["exact", "4sed", "subpixel"])
def test_hair_thin_lines_single_texels_and_borders(method):
    mask = np.zeros((40, 50), bool)
    mask[10, 5:45] = True  # one texel thick
    mask[25:40, 0] = True  # along the border
    mask[30, 30] = True  # a single texel
    emap = extrutool.bake(mask, method=method)
    truth = brute_force_distance(mask)
    slack = DISTANCE_SLACK[method] + (0.5 if method == "subpixel" else 0.0)  # to the outline, not centres
    assert (np.abs(emap.distance - truth) <= slack + 1e-5).all()
    np.testing.assert_allclose(np.linalg.norm(emap.gradient, axis=-1), 1.0, atol=1e-5)
    assert emap.gradient[8, 25, 1] < -0.9 and emap.gradient[12, 25, 1] > 0.9  # away from the line


def test_8192_square_map_is_finite_and_exact():
    size = 8192
    mask = np.zeros((size, size), bool)
    mask[1000:1200, 3000:3300] = True
    mask[7000:7001, 10:8000] = True  # a hair-thin line across most of the map
    emap = extrutool.bake(mask, method="exact", max_distance=64.0)
    rng = np.random.default_rng(1)
    rows, cols = rng.integers(0, size, 400), rng.integers(0, size, 400)

    def to_block(r, c, r0, r1, c0, c1):
        return np.hypot(np.clip(r, r0, r1 - 1) - r, np.clip(c, c0, c1 - 1) - c)

    truth = np.minimum(to_block(rows, cols, 1000, 1200, 3000, 3300), to_block(rows, cols, 7000, 7001, 10, 8000))
    np.testing.assert_allclose(emap.distance[rows, cols], np.minimum(truth, 64.0), atol=1e-3)
    sample = emap.gradient[::64, ::64]
    assert np.isfinite(sample).all()
    np.testing.assert_allclose(np.linalg.norm(sample, axis=-1), 1.0, atol=1e-5)
