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
from extrutool.baking.bake import ExtrutoolWarning
from extrutool.baking.distance import distances
from extrutool.baking.extrusion_map import DISTANCE_SLACK
from extrutool.bench import scenes

from .test_bake import brute_force_distance

random_masks = arrays(bool, st.tuples(st.integers(1, 20), st.integers(1, 20))).filter(lambda m: m.any())


@pytest.mark.parametrize("scene", ["text", "shapes"])
def test_exact_matches_scipy(scene):
    mask = scenes.text_mask(256) if scene == "text" else scenes.shapes_mask(256)
    result = distances(mask.astype(np.float32), mask, "exact")
    np.testing.assert_allclose(result.outside, ndimage.distance_transform_edt(~mask), atol=1e-3)


@pytest.mark.parametrize("seed", range(4))
def test_exact_is_bit_for_bit_scipys(seed):
    """Not just close: centre-to-centre distances are square roots of integers, bit for bit what
    scipy gives, on every call (OpenCV's vectorised square root once left some one ulp off,
    depending on where its buffers lay, and bakes differed by a level from run to run)."""
    rng = np.random.default_rng(seed)
    mask = rng.random((97, 131)) < 0.02
    mask[0, 0] = True
    expected = ndimage.distance_transform_edt(~mask).astype(np.float32)
    for _ in range(4):
        np.testing.assert_array_equal(distances(mask.astype(np.float32), mask, "exact").outside, expected)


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
    # Measured 0.012 (the pixel-centre EDT: about 0.2). Gustavson and Strand's edge law without
    # its square-root corners (linear throughout) gives 0.043, which 0.05 passed.
    assert np.abs(error).mean() <= 0.02, np.abs(error).mean()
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


def test_4sed_errors_on_sparse_masks_stay_within_the_slack():
    """Sparse points are where Danielsson's 4SED goes wrong (its (6, 0) versus (4, 4) case)."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(300):
        mask = rng.random((64, 64)) < 0.003
        if not mask.any():
            continue
        error = distances(mask.astype(np.float32), mask, "4sed").outside - ndimage.distance_transform_edt(~mask)
        assert error.min() >= -1e-4
        worst = max(worst, float(error.max()))
    assert 0.2 < worst <= DISTANCE_SLACK["4sed"]


def _thin_antialiased_lines(size: int = 128) -> np.ndarray:
    """Lines 0.4 to 1.6 texels wide at several angles, box-filtered (16 x 16 samples)."""
    samples = 16
    fine = (np.arange(size * samples) + 0.5) / samples
    x, y = np.meshgrid(fine, fine)
    inside = np.zeros(x.shape, bool)
    for k, (angle, width) in enumerate([(3.0, 0.4), (21.0, 0.7), (44.0, 1.0), (67.0, 1.3), (88.0, 1.6)]):
        a = np.radians(angle)
        offset = size * (0.15 + 0.17 * k)
        inside |= np.abs((x - offset) * np.sin(a) - (y - size / 2) * np.cos(a)) < width / 2
    return inside.reshape(size, samples, size, samples).mean(axis=(1, 3)).astype(np.float32)


@pytest.mark.parametrize("case", ["disks", "thin-lines"])
def test_subpixel_never_exceeds_the_centre_distance_by_more_than_its_slack(case):
    """The renderer's step bound assumes centre-to-centre distances; sub-pixel ones may exceed
    them only by the slack it subtracts."""
    coverage = scenes.disks_scene(256).coverage if case == "disks" else _thin_antialiased_lines()
    mask = coverage > 0.5
    subpixel = distances(coverage, mask, "subpixel").outside
    assert (subpixel - ndimage.distance_transform_edt(~mask)).max() <= DISTANCE_SLACK["subpixel"]


@pytest.mark.parametrize("method", ["exact", "4sed", "subpixel"])
def test_tileable_antialiased_shape_across_the_wrap(method):
    coverage = np.roll(scenes.disks_scene(128, count=3, seed=2).coverage, (50, 70), axis=(0, 1))
    mask = coverage > 0.5
    periodic = distances(coverage, mask, method, tileable=True, max_distance=64.0).outside
    tiled = distances(np.tile(coverage, (3, 3)), np.tile(mask, (3, 3)), method).outside[128:256, 128:256]
    assert np.abs(np.minimum(periodic, 64) - np.minimum(tiled, 64)).max() <= 1e-4


def _disk_image(background: float, noise: float = 0.0) -> np.ndarray:
    rows, cols = np.indices((96, 96)) + 0.5
    image = np.where((rows - 48) ** 2 + (cols - 40) ** 2 < 20**2, 1.0, background).astype(np.float32)
    return (
        np.clip(image + np.random.default_rng(3).normal(0, noise, image.shape), 0, 1).astype(np.float32)
        if noise
        else image
    )


@pytest.mark.parametrize(("background", "noise"), [(0.3, 0.0), (0.0, 0.01)], ids=["grey-background", "noisy"])
def test_grey_or_noisy_backgrounds_are_not_edges(background, noise):
    image = _disk_image(background, noise)
    auto = extrutool.bake(image)
    assert auto.distance_method == "exact"
    forced = extrutool.bake(image, method="subpixel")
    exact = ndimage.distance_transform_edt(~(image > 0.5))
    far = exact > 10
    # It still leaps: within the half texel to the outline and the grey texels read as coverage.
    assert np.abs(forced.distance[far] - np.minimum(exact[far], 64)).max() < 1.35  # measured 0.87 and 1.25


def test_jpeg_of_a_binary_shape_keeps_its_distances(tmp_path):
    from extrutool.core.images import write_image

    mask = scenes.shapes_mask(256)
    path = tmp_path / "shape.jpg"
    write_image(np.where(mask, 255, 0).astype(np.uint8), path)
    emap = extrutool.bake(path)
    exact = ndimage.distance_transform_edt(~mask)
    far = exact > 5
    # Measured 0: the JPEG's ringing stays clear of the 0.5 threshold, so the mask is the shape.
    assert np.abs(emap.distance[far] - np.minimum(exact[far], 64)).mean() < 0.05


def test_zero_threshold_with_subpixel_still_measures():
    scene = scenes.disks_scene(128, count=3)
    emap = extrutool.bake(scene.coverage, method="subpixel", threshold=0.0)
    assert emap.distance.max() > 10


@pytest.mark.parametrize("method", ["exact", "subpixel"])
def test_gradient_at_the_image_border_is_not_tilted(method):
    """An edge at 30 degrees running into the left border: the outermost column must point
    along the edge's normal like the columns inside (a flattened border tilts it)."""
    size, samples = 96, 8
    normal = np.array([-0.5, np.sqrt(3) / 2])  # feet of perpendiculars from column 0 stay inside
    fine = (np.arange(size * samples) + 0.5) / samples
    x, y = np.meshgrid(fine, fine)
    inside = (x * normal[0] + y * normal[1]) < 40.0
    coverage = inside.reshape(size, samples, size, samples).mean(axis=(1, 3)).astype(np.float32)
    emap = extrutool.bake(coverage, method=method)
    centres = np.arange(size) + 0.5
    cx, cy = np.meshgrid(centres, centres)
    signed = cx * normal[0] + cy * normal[1] - 40.0
    near = (signed > 0.5) & (signed < 3.0)  # outside, next to the wall, where walls are shaded
    error = scenes.angle_error_deg(emap.gradient, np.broadcast_to(normal, emap.gradient.shape))
    border, interior = error[:, 0][near[:, 0]], error[10:-10, 10:-10][near[10:-10, 10:-10]]
    # Pixel-centre fields are staircases, which a linear continuation extends less faithfully
    # than a smooth sub-pixel field; before continuing linearly both erred 16-19 degrees here.
    allowance = 5.0 if method == "exact" else 1.0
    assert border.size and border.max() <= interior.max() + allowance, (border.max(), interior.max())
