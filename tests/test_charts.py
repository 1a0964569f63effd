"""The chart map of an unwrapped atlas ("charts are walls"): which charts there are, which texels
each owns, the distance channel, and the UV sets that are no atlas.

Ground truth comes from the test's own geometry: hand-made layouts whose texels are counted by
hand, brute-force point-in-triangle and square-overlap tests per texel, brute-force distances
(a k-d tree over texel centres), random points inside triangles, and xatlas's own chart count.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from extrutool.baking.charts import (
    CHART_MAP_SIZE,
    EDGE_REACH_TEXELS,
    MAX_CHARTS,
    MAX_DISTANCE,
    OVERLAP_TOLERANCE,
    chart_labels,
    chart_map,
    chart_map_with_reason,
    uv_charts,
)
from extrutool.gltf.document import load_document, primitive_indices
from extrutool.unwrap.unwrap import unwrap_document

from . import procedural


def quad(u0: float, v0: float, u1: float, v1: float) -> tuple[np.ndarray, np.ndarray]:
    """Four corners of a UV rectangle and its two triangles."""
    uvs = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
    return uvs, np.array([[0, 1, 2], [0, 2, 3]])


def layout(*pieces: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Separate pieces (each with its own vertices, numbered from 0) as one UV set."""
    uvs, indices, offset = [], [], 0
    for piece_uvs, piece_indices in pieces:
        uvs.append(piece_uvs)
        indices.append(piece_indices + offset)
        offset += len(piece_uvs)
    return np.concatenate(uvs), np.concatenate(indices)


def triangle(*corners: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    return np.array(corners, float), np.array([[0, 1, 2]])


def points_in_triangles(uvs: np.ndarray, indices: np.ndarray, per_triangle: int, seed: int = 0) -> np.ndarray:
    """Random points strictly inside each triangle: (M, per_triangle, 2)."""
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet((1.0, 1.0, 1.0), size=(len(indices), per_triangle))
    weights = 0.998 * weights + 0.002 / 3  # off the edges: a point on a texel border reads the next
    return np.einsum("mpk,mkd->mpd", weights, uvs[indices].astype(np.float64))


def texel_of(points: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of the texel holding each UV point: row from v, column from u."""
    index = np.clip(np.floor(points * size).astype(int), 0, size - 1)
    return index[..., 1], index[..., 0]


def brute_force_distance(labels: np.ndarray, at: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Centre-to-centre distance from each texel (or those ``at`` rows and columns) to the
    nearest texel of another label."""
    rows, cols = np.indices(labels.shape)
    centres = np.column_stack([rows.ravel(), cols.ravel()]).astype(float)
    flat = labels.ravel()
    asked = np.arange(flat.size) if at is None else np.ravel_multi_index(at, labels.shape)
    distance = np.full(asked.shape, np.inf)
    for value in np.unique(flat[asked]):
        mine, others = flat[asked] == value, flat != value
        if others.any():
            distance[mine] = cKDTree(centres[others]).query(centres[asked[mine]])[0]
    return distance.reshape(labels.shape) if at is None else distance


def stored_distance(distance: np.ndarray) -> np.ndarray:
    return np.minimum(np.floor(distance), MAX_DISTANCE)


def square_meets_triangle(col: int, row: int, corners: np.ndarray) -> bool:
    """Whether the open texel square meets the (closed) triangle: separating axes, by hand."""
    square = np.array([[col, row], [col + 1, row], [col + 1, row + 1], [col, row + 1]], float)
    axes = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    for k in range(3):
        edge = corners[(k + 1) % 3] - corners[k]
        axes.append(np.array([-edge[1], edge[0]]))
    for axis in axes:
        if not axis.any():
            continue
        a, b = square @ axis, corners @ axis
        if a.max() <= b.min() + 1e-9 or b.max() <= a.min() + 1e-9:
            return False
    return True


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def centre_in_triangle(col: int, row: int, corners: np.ndarray) -> bool:
    p = np.array([col + 0.5, row + 0.5])
    sides = [cross(corners[(k + 1) % 3] - corners[k], p - corners[k]) for k in range(3)]
    area = cross(corners[1] - corners[0], corners[2] - corners[0])
    return abs(area) > 1e-9 and (all(s >= -1e-9 for s in sides) or all(s <= 1e-9 for s in sides))


# ---------------------------------------------------------------------------------------------
# charts


def test_one_quad_is_one_chart_and_no_atlas():
    uvs, indices = quad(0.1, 0.1, 0.9, 0.9)
    assert uv_charts(uvs, indices).tolist() == [0, 0]
    result, why = chart_map_with_reason(uvs, indices, 32)
    assert result is None and why == "1 chart"


def test_charts_join_across_split_vertices_with_equal_uvs_but_not_across_a_corner():
    # Four triangles: 0 and 1 share an edge through two *different* vertices with equal UVs
    # (split for normals, one a float's noise off); 2 shares only a corner with 1; 3 shares an
    # edge with 2 by index.
    uvs = np.array(
        [
            [0.1, 0.1], [0.3, 0.1], [0.1, 0.3],  # triangle 0
            [0.3 + 1e-9, 0.1], [0.1, 0.3], [0.3, 0.3],  # triangle 1: copies of 0's corners 1 and 2
            [0.5, 0.5], [0.7, 0.5],  # triangle 2: corner (0.3, 0.3) is vertex 5
            [0.7, 0.7],  # triangle 3 with 2's vertices 6 and 7
        ]
    )  # fmt: skip
    indices = np.array([[0, 1, 2], [3, 5, 4], [5, 6, 7], [6, 8, 7]])
    assert uv_charts(uvs, indices).tolist() == [0, 0, 1, 1]


def test_uv_charts_are_numbered_in_order_of_appearance():
    uvs, indices = layout(
        quad(0.6, 0.6, 0.9, 0.9), quad(0.1, 0.1, 0.4, 0.4), triangle((0.1, 0.6), (0.3, 0.6), (0.1, 0.8))
    )
    assert uv_charts(uvs, indices).tolist() == [0, 0, 1, 1, 2]
    shuffled = indices[[4, 2, 0, 3, 1]]
    assert uv_charts(uvs, shuffled).tolist() == [0, 1, 2, 1, 2]


# ---------------------------------------------------------------------------------------------
# labels


def test_two_quads_are_an_atlas_with_labels_at_known_texels():
    # At 20 texels, [0.1, 0.4] is texels 2 to 8: centres 2.5 ... 7.5, so columns 2-7 and rows
    # 2-7 hold the chart exactly (its edges lie on texel borders, so no texel is merely touched);
    # the reach adds the ring round it (rows and columns 1 and 8). The second quad comes first
    # in the indices, so it is chart 0 (label 1).
    uvs, indices = layout(quad(0.6, 0.6, 0.9, 0.9), quad(0.1, 0.1, 0.4, 0.4))
    rgba = chart_map(uvs, indices, 20)
    assert rgba.shape == (20, 20, 4) and rgba.dtype == np.uint8
    labels = chart_labels(rgba)
    expected = np.zeros((20, 20), int)
    expected[1:9, 1:9] = 2  # [0.1, 0.4]: texels 2-7, ring 1 and 8
    expected[11:19, 11:19] = 1  # [0.6, 0.9]: texels 12-17, ring 11 and 18
    np.testing.assert_array_equal(labels, expected)
    assert (rgba[..., 3] == 255).all() and (rgba[..., 1] == 0).all()


def test_v_points_down_the_rows_and_u_along_the_columns():
    # A chart near v = 0 and u = 1 lies in the top rows and the right-hand columns.
    uvs, indices = layout(quad(0.7, 0.05, 0.95, 0.25), quad(0.05, 0.6, 0.35, 0.95))
    labels = chart_labels(chart_map(uvs, indices, 40))
    rows, cols = np.nonzero(labels == 1)
    assert rows.max() < 12 and cols.min() > 26
    rows, cols = np.nonzero(labels == 2)
    assert rows.min() > 22 and cols.max() < 16


def test_labels_match_brute_force_centres_touches_and_reach():
    # Triangles in a grid of cells, jittered, some thinner than a texel, two nearly touching.
    rng = np.random.default_rng(7)
    pieces = []
    for cy in range(4):
        for cx in range(4):
            centre = np.array([cx + 0.5, cy + 0.5]) / 4
            pieces.append((centre + rng.uniform(-0.1, 0.1, (3, 2)), np.array([[0, 1, 2]])))
    pieces.append(triangle((0.02, 0.015), (0.23, 0.02), (0.23, 0.024)))  # a sliver
    pieces.append(triangle((0.5, 0.01), (0.5, 0.01), (0.5, 0.01)))  # no area: no chart
    uvs, indices = layout(*pieces)
    size = 36
    result, why = chart_map_with_reason(uvs, indices, size)
    assert why == ""
    corners = uvs[indices] * size
    chart = uv_charts(uvs, indices)
    assert chart[-1] == -1 and chart.max() == 16
    claimed = np.zeros((size, size), int)
    for row in range(size):
        for col in range(size):
            owners = {chart[t] + 1 for t in range(len(indices) - 1) if centre_in_triangle(col, row, corners[t])}
            if not owners:
                owners = {chart[t] + 1 for t in range(len(indices) - 1) if square_meets_triangle(col, row, corners[t])}
            if len(owners) == 1:
                claimed[row, col] = owners.pop()
    labels = chart_labels(result)
    np.testing.assert_array_equal(labels[claimed > 0], claimed[claimed > 0])
    # Every other texel: the label of a nearest claimed texel within the reach, else none.
    for row, col in zip(*np.nonzero(claimed == 0), strict=True):
        near = [
            (math.hypot(dr, dc), claimed[row + dr, col + dc])
            for dr in (-1, 0, 1)
            for dc in (-1, 0, 1)
            if 0 <= row + dr < size and 0 <= col + dc < size and claimed[row + dr, col + dc]
        ]
        assert all(d <= EDGE_REACH_TEXELS for d, _ in near)
        nearest = min((d for d, _ in near), default=None)
        allowed = {label for d, label in near if d == nearest} or {0}
        assert labels[row, col] in allowed, (row, col)


def test_every_point_of_a_triangle_reads_its_own_chart():
    # Slivers thinner than a texel and a fan of tiny triangles included: the texel under any
    # point of a chart names that chart.
    pieces = [
        quad(0.05, 0.05, 0.45, 0.45),
        triangle((0.55, 0.05), (0.95, 0.07), (0.95, 0.072)),
        triangle((0.6, 0.2), (0.61, 0.9), (0.602, 0.9)),
    ]
    angles = np.linspace(0, 2 * np.pi, 13)
    ring = np.column_stack([0.25 + 0.02 * np.cos(angles[:-1]), 0.75 + 0.02 * np.sin(angles[:-1])])
    fan_uvs = np.vstack([[0.25, 0.75], ring])
    fan = np.array([[0, 1 + k, 1 + (k + 1) % 12] for k in range(12)])
    pieces.append((fan_uvs, fan))
    uvs, indices = layout(*pieces)
    for size in (64, 256):
        labels = chart_labels(chart_map(uvs, indices, size))
        points = points_in_triangles(uvs, indices, 200)
        rows, cols = texel_of(points, size)
        np.testing.assert_array_equal(
            labels[rows, cols], np.broadcast_to(uv_charts(uvs, indices)[:, None] + 1, rows.shape)
        )


def test_a_mesh_whose_edges_run_through_texel_centres_claims_each_centre_once():
    # An 8 x 8 grid of cells, corners on texel centres, split by alternating diagonals and wound
    # either way: every centre inside lies on an edge or a corner, shared by up to six
    # triangles. Were any claimed twice, most of the chart would count as overlapping.
    size, cells = 16, 8
    ticks = (np.arange(cells + 1) + 3.5) / size
    grid_u, grid_v = np.meshgrid(ticks, ticks)
    grid = np.column_stack([grid_u.ravel(), grid_v.ravel()])
    rng = np.random.default_rng(11)
    faces = []
    for row in range(cells):
        for col in range(cells):
            a, b = row * (cells + 1) + col, row * (cells + 1) + col + 1
            c, d = a + cells + 1, b + cells + 1
            pair = [[a, b, d], [a, d, c]] if (row + col) % 2 else [[a, b, c], [b, d, c]]
            faces += [face[::-1] if rng.random() < 0.5 else face for face in pair]
    uvs, indices = layout((grid, np.array(faces)), quad(0.9, 0.9, 1.0, 1.0))
    rgba, why = chart_map_with_reason(uvs, indices, size)
    assert why == ""
    labels = chart_labels(rgba)
    assert (labels[3:12, 3:12] == 1).all()  # centres 3.5 ... 11.5: the grid's, edges included


def test_far_texels_stay_empty():
    uvs, indices = layout(quad(0.1, 0.1, 0.2, 0.2), quad(0.8, 0.8, 0.9, 0.9))
    labels = chart_labels(chart_map(uvs, indices, 100))
    assert labels[50, 50] == 0 and labels[0, 99] == 0
    assert (labels > 0).sum() == 2 * 12 * 12  # 10 x 10 texels each, and their rings


def test_hundreds_of_charts_use_the_green_channel():
    pieces = []
    for row in range(18):
        for col in range(18):
            u, v = (col + 0.2) / 18, (row + 0.2) / 18
            pieces.append(triangle((u, v), (u + 0.6 / 18, v), (u, v + 0.6 / 18)))
    uvs, indices = layout(*pieces)
    rgba = chart_map(uvs, indices, 256)
    centroids = uvs[indices].mean(axis=1)
    rows, cols = texel_of(centroids, 256)
    assert rgba[rows, cols, 1].max() == 1  # 324 charts: labels past 255 carry into G
    np.testing.assert_array_equal(
        rgba[rows, cols, 0].astype(int) + 256 * rgba[rows, cols, 1].astype(int), np.arange(1, len(indices) + 1)
    )


# ---------------------------------------------------------------------------------------------
# distances


@pytest.mark.parametrize("gap", [0.3, 0.04])  # apart, and near enough that the reach joins them
def test_distance_channel_matches_brute_force(gap):
    # Two charts side by side, a third below both (so near that it borders them in the map), and
    # random triangles further down.
    rng = np.random.default_rng(3)
    pieces = [quad(0.05, 0.05, 0.45, 0.3), quad(0.45 + gap, 0.05, 0.95, 0.3), quad(0.05, 0.34, 0.95, 0.5)]
    for k in range(6):
        centre = np.array([0.1 + 0.15 * k, 0.7])
        pieces.append((centre + rng.uniform(-0.06, 0.06, (3, 2)), np.array([[0, 1, 2]])))
    uvs, indices = layout(*pieces)
    rgba = chart_map(uvs, indices, 48)
    labels = chart_labels(rgba)
    beside = set(zip(labels[:, :-1].ravel(), labels[:, 1:].ravel(), strict=True))
    below = set(zip(labels[:-1, :].ravel(), labels[1:, :].ravel(), strict=True))
    assert (1, 3) in below and (2, 3) in below
    assert ((1, 2) in beside) == (gap < 0.1)
    np.testing.assert_array_equal(rgba[..., 2], stored_distance(brute_force_distance(labels)))


def test_distance_is_floored_and_capped():
    # A chart filling most of a 600-texel map: its middle is over 255 texels from the rest.
    # Checked on its middle row and column and on random texels.
    uvs, indices = layout(quad(0.0, 0.0, 0.96, 0.96), quad(0.98, 0.98, 1.0, 1.0))
    rgba = chart_map(uvs, indices, 600)
    rng = np.random.default_rng(5)
    line = np.arange(600)
    rows = np.concatenate([np.full(600, 290), line, rng.integers(0, 600, 3000)])
    cols = np.concatenate([line, np.full(600, 290), rng.integers(0, 600, 3000)])
    distance = brute_force_distance(chart_labels(rgba), (rows, cols))
    stored = rgba[rows, cols, 2]
    np.testing.assert_array_equal(stored, stored_distance(distance))
    assert rgba[290, 290, 2] == MAX_DISTANCE and distance[290] > MAX_DISTANCE
    fractional = (distance < MAX_DISTANCE) & (distance != np.floor(distance))
    assert fractional.any() and (stored[fractional] < distance[fractional]).all()


# ---------------------------------------------------------------------------------------------
# what is not an atlas


def test_a_quad_mapped_twice_is_no_atlas():
    # The same rectangle twice, each copy with its own vertices (as a cube whose faces each fill
    # the square has them): their equal UV edges make them one chart, folded over itself.
    uvs, indices = layout(quad(0.2, 0.2, 0.8, 0.8), quad(0.2, 0.2, 0.8, 0.8), quad(0.0, 0.9, 0.05, 0.95))
    # At 64 texels the rectangle holds 38 x 38 centres, each claimed twice, the small quad 3 x 3.
    result, why = chart_map_with_reason(uvs, indices, 64)
    assert result is None and why == f"charts overlap on {100 * 38**2 / (38**2 + 3**2):.3g}% of their texels"


def test_overlapping_charts_are_no_atlas():
    # [0.1, 0.6] and [0.4, 0.9] at 64 texels: centres 6-37 and 26-57 on each axis, so 12 x 12
    # of the 32 x 32 + 32 x 32 - 12 x 12 covered centres are claimed twice.
    uvs, indices = layout(quad(0.1, 0.1, 0.6, 0.6), quad(0.4, 0.4, 0.9, 0.9))
    result, why = chart_map_with_reason(uvs, indices, 64)
    assert result is None and why == f"charts overlap on {100 * 12**2 / (2 * 32**2 - 12**2):.3g}% of their texels"


def centres_between(low: float, high: float, size: int) -> int:
    """How many texel centres (k + 0.5) / size lie in [low, high)."""
    return math.ceil(high * size - 0.5) - math.ceil(low * size - 0.5)


@pytest.mark.parametrize("size", [16, 1024])
def test_charts_meeting_on_a_line_of_centres_share_none_of_them(size):
    # Chart 1's right edge is chart 2's left edge (not one UV edge: their ends differ), on the
    # column of texel centres size / 2: the top-left rule gives each of them to chart 2 alone.
    column = size // 2
    line = (column + 0.5) / size
    uvs, indices = layout(quad(0.1, 0.1, line, 0.9), quad(line, 0.3, 0.9, 0.7))
    rgba, why = chart_map_with_reason(uvs, indices, size)
    assert why == ""
    labels = chart_labels(rgba)
    rows = slice(math.ceil(0.3 * size), math.floor(0.7 * size))  # chart 2's rows, whole
    assert (labels[rows, column - 1] == 1).all() and (labels[rows, column] == 2).all()


def test_charts_bleeding_into_each_other_by_a_hair_pass_under_the_tolerance():
    # The charts overlap by 0.4 texel round the middle column's centres: that column, along
    # chart 2's rows, is claimed twice. At 1024 that is 0.1% of the covered centres, at 16 more
    # than the tolerance.
    def bleeding(size: int) -> tuple[tuple[np.ndarray, np.ndarray], float]:
        line = (size // 2 + 0.5) / size
        left, right = line + 0.2 / size, line - 0.2 / size
        shared = centres_between(0.3, 0.7, size)
        covered = centres_between(0.1, left, size) * centres_between(0.1, 0.9, size)
        covered += centres_between(right, 0.9, size) * shared - shared
        return layout(quad(0.1, 0.1, left, 0.9), quad(right, 0.3, 0.9, 0.7)), shared / covered

    (uvs, indices), share = bleeding(1024)
    assert 0.0005 < share < OVERLAP_TOLERANCE
    labels = chart_labels(chart_map(uvs, indices, 1024))
    assert (labels[310:716, 511] == 1).all() and (labels[310:716, 513] == 2).all()
    assert set(np.unique(labels[310:716, 512])) <= {1, 2}
    small, share = bleeding(16)
    assert share > OVERLAP_TOLERANCE
    assert chart_map_with_reason(*small, 16) == (None, f"charts overlap on {100 * share:.3g}% of their texels")


def test_uvs_outside_the_square_are_no_atlas():
    tiled = layout(quad(0.1, 0.1, 0.4, 0.4), quad(1.2, 0.1, 1.8, 0.4))
    result, why = chart_map_with_reason(*tiled, 64)
    assert result is None and "unit square" in why
    below = layout(quad(0.1, -0.3, 0.4, 0.4), quad(0.6, 0.6, 0.9, 0.9))
    assert chart_map(*below, 64) is None
    # Float noise at the square's edge is no tiling.
    edge = layout(quad(0.0, 0.0, 0.4, 1.0 + 1e-5), quad(0.6, -1e-6, 1.0, 0.9))
    assert chart_map(*edge, 64) is not None


def test_the_split_box_with_every_face_on_the_whole_square_is_no_atlas(tmp_path):
    document = load_document(procedural.split_box(tmp_path / "split-box.glb"))
    primitive = document.gltf.meshes[0].primitives[0]
    uvs = document.read(primitive.attributes.TEXCOORD_0)
    assert chart_map(uvs, primitive_indices(document, primitive, "box"), 64) is None


# ---------------------------------------------------------------------------------------------
# xatlas


@pytest.mark.parametrize("builder", [procedural.shared_box, procedural.cylinder])
def test_an_xatlas_unwrap_gives_its_charts_and_each_triangle_reads_its_own(tmp_path, builder):
    document = load_document(builder(tmp_path / "mesh.glb"))
    (done,) = unwrap_document(document)
    primitive = document.gltf.meshes[0].primitives[0]
    uvs = document.read(getattr(primitive.attributes, done.uv_set)).astype(np.float64)
    indices = primitive_indices(document, primitive, done.name)
    chart = uv_charts(uvs, indices)
    assert chart.max() + 1 == done.charts >= 2
    rgba = chart_map(uvs, indices, CHART_MAP_SIZE)
    labels = chart_labels(rgba)
    assert set(np.unique(labels)) == set(range(done.charts + 1))
    rows, cols = texel_of(uvs[indices].mean(axis=1), CHART_MAP_SIZE)
    np.testing.assert_array_equal(labels[rows, cols], chart + 1)
    rows, cols = texel_of(points_in_triangles(uvs, indices, 50), CHART_MAP_SIZE)
    np.testing.assert_array_equal(labels[rows, cols], np.broadcast_to(chart[:, None] + 1, rows.shape))


# ---------------------------------------------------------------------------------------------
# degenerate and bad input


def test_zero_area_triangles_are_no_charts_and_break_nothing():
    collapsed = (np.array([[0.5, 0.5]] * 3), np.array([[0, 1, 2]]))
    segment = triangle((0.1, 0.8), (0.3, 0.8), (0.2, 0.8))
    uvs, indices = layout(collapsed, segment, quad(0.1, 0.1, 0.3, 0.3), quad(0.6, 0.1, 0.9, 0.3))
    assert uv_charts(uvs, indices).tolist() == [-1, -1, 0, 0, 1, 1]
    labels = chart_labels(chart_map(uvs, indices, 32))
    assert labels[16, 16] == 0 and labels[25, 6] == 0 and set(np.unique(labels)) == {0, 1, 2}
    # A zero-area triangle inside a chart belongs to it and changes nothing.
    inside = layout(quad(0.1, 0.1, 0.3, 0.3), quad(0.6, 0.1, 0.9, 0.3))
    with_sliver = (np.vstack([inside[0], [[0.2, 0.2]]]), np.vstack([inside[1], [[0, 2, 8]]]))
    assert uv_charts(*with_sliver).tolist() == [0, 0, 1, 1, 0]
    np.testing.assert_array_equal(chart_map(*with_sliver, 32), chart_map(*inside, 32))
    only_degenerate = layout(collapsed, segment)
    assert chart_map_with_reason(*only_degenerate, 32) == (None, "0 charts")


def test_empty_and_single_triangle_inputs():
    assert chart_map_with_reason(np.zeros((0, 2)), np.zeros((0, 3), int), 16) == (None, "0 charts")
    assert chart_map_with_reason(np.zeros((4, 2)), np.zeros((0,), int), 16) == (None, "0 charts")
    assert uv_charts(np.zeros((0, 2)), np.zeros((0, 3), int)).shape == (0,)
    single = triangle((0.1, 0.1), (0.9, 0.1), (0.1, 0.9))
    assert chart_map_with_reason(*single, 16) == (None, "1 chart")


def test_a_one_texel_map_is_finite():
    uvs, indices = layout(quad(0.1, 0.1, 0.4, 0.4), quad(0.6, 0.6, 0.9, 0.9))
    rgba = chart_map(uvs, indices, 1)
    assert rgba is None or (rgba.shape == (1, 1, 4) and rgba[0, 0, 3] == 255)
    uvs, indices = layout(quad(0.1, 0.1, 0.9, 0.9), quad(0.0, 0.0, 0.02, 0.02))
    rgba = chart_map(uvs, indices, 1)
    assert chart_labels(rgba)[0, 0] == 1 and rgba[0, 0, 2] == MAX_DISTANCE  # nothing else in the map


def test_non_finite_uvs_are_no_atlas():
    uvs, indices = layout(quad(0.1, 0.1, 0.4, 0.4), quad(0.6, 0.6, 0.9, 0.9))
    uvs[5, 0] = np.nan
    assert chart_map_with_reason(uvs, indices, 16) == (None, "UVs are not finite")
    # The triangle with the NaN corner has no area; its neighbour keeps the chart.
    with np.errstate(all="raise"):
        assert uv_charts(uvs, indices).tolist() == [0, 0, 1, 1]


def test_more_charts_than_sixteen_bits_hold_is_no_atlas():
    count = MAX_CHARTS + 1
    corner = np.column_stack([np.arange(count) % 300, np.arange(count) // 300]) / 300
    uvs = np.repeat(corner, 3, axis=0) + np.tile([[0, 0], [1e-3, 0], [0, 1e-3]], (count, 1))
    result, why = chart_map_with_reason(uvs, np.arange(3 * count).reshape(-1, 3), 16)
    assert result is None and why == f"{count} charts, more than the chart map's {MAX_CHARTS}"


@pytest.mark.parametrize("size", [0, -4, 1.5, True, "64", 10**6])
def test_nonsense_sizes_are_a_value_error(size):
    uvs, indices = layout(quad(0.1, 0.1, 0.4, 0.4), quad(0.6, 0.6, 0.9, 0.9))
    with pytest.raises(ValueError, match="chart map size"):
        chart_map(uvs, indices, size)


@pytest.mark.parametrize(
    ("uvs", "indices", "match"),
    [
        (np.zeros((4, 3)), np.array([[0, 1, 2]]), "N x 2"),
        (np.zeros((4, 2)), np.array([[0, 1]]), "M x 3"),
        (np.zeros((4, 2)), np.array([[0.0, 1.0, 2.0]]), "M x 3"),
        (np.zeros((4, 2)), np.array([[0, 1, 4]]), r"\[0, 4\)"),
        (np.zeros((4, 2)), np.array([[0, -1, 2]]), r"\[0, 4\)"),
    ],
)
def test_malformed_arrays_are_a_value_error(uvs, indices, match):
    with pytest.raises(ValueError, match=match):
        chart_map(uvs, indices, 16)
