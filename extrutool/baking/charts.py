"""The chart map: which UV chart of an unwrapped atlas each texel belongs to, and how far it is
from any other, so the march can treat a chart's edge as a wall ("charts are walls").

The layout is docs/rendering.md's ("Floors, engraving and charts"): an RGBA8 image in the
extrusion's UV space, row 0 at v = 0 and texel (i, j) covering u in [i/size, (i+1)/size) and v in
[j/size, (j+1)/size); ``R + 256 G`` is the chart's number + 1 (0: no chart), ``B`` the distance in
texels, floored and capped at 255, from the texel's centre to the nearest centre of a texel with
another number (0 included), ``A`` 255.

How it is made:

1. Charts (:func:`uv_charts`): the connected components of triangles sharing an edge *in UV
   space*. Corners are matched by their quantised UVs, not by vertex index, since a glTF splits
   vertices for normals (or anything else) where its UVs stay continuous. A component without UV
   area (every triangle collapsed) is no chart: nothing on it can be marched.
2. Rasterising (:func:`_rasterize`), scanline runs per triangle and texel row: a texel whose
   *centre* lies in a triangle (the top-left rule of GPU rasterisers, so a centre on an edge two
   triangles share is claimed once) takes its chart's number; one the triangle merely *touches*
   (its square's interior meets the triangle) takes it too where no centre claim lies. Touches
   keep charts thinner than a texel (slivers, far-away faces) in the map, so the texel under
   every point of a triangle names its chart. A centre two triangles claim, of one chart or of
   two, is an overlap; a texel several charts claim is left to the reach.
3. Reach (:data:`EDGE_REACH_TEXELS`): every empty texel within 1.5 texels of a chart takes its
   nearest labelled texel's number, so reads at a chart's very edge (interpolated UVs a hair
   outside a triangle) still find it. Touches and reach take up to two texels of the padding on
   each side (xatlas pads by 4 at its resolution); where two charts do meet, they border each
   other, and the distances stay exact.
4. Distances (:func:`_distance_to_other_labels`): exact Euclidean distances between texel
   centres, floored. Floored, the stored value is never more than the true one, which the march's
   step bound (the stored distance less the half diagonal and the point's offset from its texel's
   centre, as for the extrusion map's own B) relies on. Two Euclidean transforms of the whole
   map (the background's and the charts') are about half the cost.

A UV set that is not an atlas gives ``None`` (:func:`chart_map_with_reason` says why): fewer than
two charts, more than 65535 (the 16 bits of R and G), UVs outside [0, 1] beyond
:data:`UV_TOLERANCE` (tiled or wrapped UVs), or triangles that overlap on more than
:data:`OVERLAP_TOLERANCE` of the texels they cover (stacked or mirrored islands, a cube whose six
faces each fill the square, folded charts).
"""

from __future__ import annotations

import numpy as np

CHART_MAP_SIZE = 1024
MAX_CHART_MAP_SIZE = 8192
MAX_CHARTS = 65535  # R + 256 G holds the chart's number + 1
MAX_DISTANCE = 255  # B's cap, in texels

#: UVs within this of the unit square still count as inside it (float noise in a writer's
#: output, about a texel at 1024); anything further out is tiled or wrapped, not an atlas.
UV_TOLERANCE = 1e-3

#: The share of centre-covered texels that may lie in two triangles at once before the UVs count
#: as overlapping. The top-left rule claims a centre on a shared edge once, so what remains is
#: real: xatlas's slight folds (0.005% of the texels of a thousand-chart atlas of a noisy
#: sphere), packers that let borders bleed into each other by a hair (a column of centres along
#: a seam: 0.1% of a 1024 map's texels for a seam as long as the map). Islands really stacked on
#: one another (mirrored halves, repeated parts, a cube's six faces on one square) share tens of
#: percent.
OVERLAP_TOLERANCE = 0.005

#: Empty texels this near a chart (in texels, centre to centre) join it: its 8-neighbourhood.
EDGE_REACH_TEXELS = 1.5

#: UVs are matched on a grid this fine (2^-20: a thousandth of a texel at 1024, a hundredth at
#: 8192): copies of one vertex (split for normals) land on one point; distinct corners of an
#: atlas lie texels apart.
_UV_QUANTUM = 2.0**-20

#: Twice a triangle's area in texels² below which it is a segment or a point: its orientation,
#: and so which side of an edge is inside, is float noise.
_FLAT_AREA2 = 1e-8


def uv_charts(uvs: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Each triangle's chart: 0, 1, ... in the order charts first appear in ``indices``, or -1 for
    a triangle of a component without UV area.

    Triangles are in one chart when a chain of them links them, each sharing an edge with the
    next whose two UV endpoints coincide (after quantising to :data:`_UV_QUANTUM`). Sharing only a
    corner does not link them.
    """
    # scipy at the point of use: importing it would add tenths of a second to every start-up.
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    uvs, indices = _checked(uvs, indices)
    triangles = len(indices)
    if triangles == 0:
        return np.zeros(0, np.int64)
    # Vertices with one UV become one UV vertex. Non-finite UVs (which make no chart) share a
    # point far from the square, so they cast without warnings.
    used, local = np.unique(indices, return_inverse=True)
    scaled = uvs[used].astype(np.float64) / _UV_QUANTUM
    quantised = np.round(np.clip(np.where(np.isfinite(scaled), scaled, -(2.0**40)), -(2.0**50), 2.0**50))
    quantised = quantised.astype(np.int64)
    _, uv_vertex = np.unique(quantised, axis=0, return_inverse=True)
    corners = uv_vertex.reshape(-1)[local.reshape(indices.shape)]
    edges = np.sort(np.stack([corners, np.roll(corners, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(triangles), 3)
    real = edges[:, 0] != edges[:, 1]  # a collapsed edge is a point, which links nothing
    _, edge_id = np.unique(edges[real], axis=0, return_inverse=True)
    # Bipartite graph: triangles are nodes 0..M-1, edges the nodes after them.
    rows = owner[real]
    cols = triangles + edge_id.reshape(-1)
    nodes = triangles + (int(edge_id.max()) + 1 if len(edge_id) else 0)
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(nodes, nodes))
    _, component = connected_components(graph, directed=False)
    component = component[:triangles]
    # Number components by first appearance, and drop those without area.
    first_seen, first_index, compact = np.unique(component, return_index=True, return_inverse=True)
    with np.errstate(invalid="ignore"):
        twice_area = np.nan_to_num(np.abs(_twice_area(uvs[indices].astype(np.float64))), posinf=0.0)
    area = np.bincount(compact.reshape(-1), weights=twice_area, minlength=len(first_seen))
    has_area = 0.5 * area > _UV_QUANTUM**2
    order = np.argsort(first_index, kind="stable")
    number = np.full(len(first_seen), -1, np.int64)
    kept = order[has_area[order]]
    number[kept] = np.arange(len(kept))
    return number[compact.reshape(-1)]


def chart_map(uvs: np.ndarray, indices: np.ndarray, size: int = CHART_MAP_SIZE) -> np.ndarray | None:
    """The chart map (``size`` x ``size`` x 4, uint8, the layout in the module's docstring) of
    the atlas ``uvs`` (N x 2, glTF convention) with triangles ``indices`` (M x 3), or ``None``
    when the UVs are not an atlas of at least two charts that do not overlap."""
    return chart_map_with_reason(uvs, indices, size)[0]


def chart_map_with_reason(
    uvs: np.ndarray, indices: np.ndarray, size: int = CHART_MAP_SIZE
) -> tuple[np.ndarray | None, str]:
    """:func:`chart_map`, and why the UVs are not an atlas (``""`` when they are), in words a
    warning can quote: "1 chart", "charts overlap on 12.5% of their texels", ..."""
    if isinstance(size, bool) or not isinstance(size, int | np.integer) or not 1 <= size <= MAX_CHART_MAP_SIZE:
        raise ValueError(f"chart map size must be an integer from 1 to {MAX_CHART_MAP_SIZE} texels, got {size!r}")
    size = int(size)
    uvs, indices = _checked(uvs, indices)
    used = uvs[np.unique(indices)] if len(indices) else uvs[:0]
    if not np.isfinite(used).all():
        return None, "UVs are not finite"
    if len(used) and (used.min() < -UV_TOLERANCE or used.max() > 1 + UV_TOLERANCE):
        return None, "UVs leave the unit square (tiled or wrapped, not an atlas)"
    chart = uv_charts(uvs, indices)
    charts = int(chart.max(initial=-1)) + 1
    if charts < 2:
        return None, f"{charts} chart{'s' if charts != 1 else ''}"
    if charts > MAX_CHARTS:
        return None, f"{charts} charts, more than the chart map's {MAX_CHARTS}"
    keep = chart >= 0
    labels, overlap = _rasterize(uvs[indices[keep]].astype(np.float64) * size, chart[keep] + 1, size)
    if overlap > OVERLAP_TOLERANCE:
        return None, f"charts overlap on {100 * overlap:.3g}% of their texels"
    labels = _reach_out(labels)
    rgba = np.empty((size, size, 4), np.uint8)
    rgba[..., 0] = labels & 255
    rgba[..., 1] = labels >> 8
    rgba[..., 2] = _distance_to_other_labels(labels)
    rgba[..., 3] = 255
    return rgba, ""


def chart_labels(rgba: np.ndarray) -> np.ndarray:
    """The chart number + 1 of each texel of a chart map (0: none): ``R + 256 G``."""
    return rgba[..., 0].astype(np.int32) | (rgba[..., 1].astype(np.int32) << 8)


# ---------------------------------------------------------------------------------------------
# helpers


def _checked(uvs: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    uvs = np.asarray(uvs)
    indices = np.asarray(indices)
    if uvs.ndim != 2 or uvs.shape[1] != 2 or not np.issubdtype(uvs.dtype, np.number):
        raise ValueError(f"UVs must be an N x 2 array of numbers, got shape {uvs.shape} of {uvs.dtype}")
    if indices.size == 0:
        return uvs, np.zeros((0, 3), np.int64)
    if indices.ndim != 2 or indices.shape[1] != 3 or not np.issubdtype(indices.dtype, np.integer):
        raise ValueError(f"indices must be an M x 3 array of integers, got shape {indices.shape} of {indices.dtype}")
    if indices.min() < 0 or indices.max() >= len(uvs):
        raise ValueError(f"indices must lie in [0, {len(uvs)}), got {indices.min()} to {indices.max()}")
    return uvs, indices.astype(np.int64, copy=False)


def _twice_area(corners: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle (M x 3 x 2 corners); the sign is its winding."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def _rasterize(corners: np.ndarray, labels: np.ndarray, size: int) -> tuple[np.ndarray, float]:
    """Rasterise triangles (M x 3 x 2, in texels) with their labels (>= 1) into a size x size
    label image; returns it and the share of centre-claimed texels that two triangles claim.

    Row by row: each triangle crossing a row of texels claims two runs of it, the *centres* its
    cut along the row's centre line holds, and the texels its cut through the row's whole strip
    *touches*. Flat triangles (segments, points) claim no centre but touch what their segment
    crosses. A run is two entries of a difference array per row, so the cost is the number of
    (triangle, row) pairs plus the image, however large the triangles. Touch runs carry a count,
    the label and its square: a texel that one label alone touches has count * sum of squares =
    sum², one several labels touch does not. Centre claims overrule touches; a texel several
    labels touch, or whose centre two triangles hold, stays empty (the reach gives it to a chart
    beside it).
    """
    area2 = _twice_area(corners)
    flat = np.abs(area2) <= _FLAT_AREA2
    low_y, high_y = corners[:, :, 1].min(axis=1), corners[:, :, 1].max(axis=1)
    first_row = np.floor(low_y)
    rows_per = np.maximum(np.ceil(high_y) - 1, first_row) - first_row + 1
    triangle = np.repeat(np.arange(len(corners)), rows_per.astype(np.int64))
    row = first_row[triangle] + (
        np.arange(len(triangle)) - np.repeat(np.cumsum(rows_per) - rows_per, rows_per.astype(np.int64))
    )
    on_map = (row >= 0) & (row < size)
    triangle, row = triangle[on_map], row[on_map]

    # Edges as 3 x pairs arrays, edge k from corner k to corner k + 1 (reductions over the
    # three edges run along the first axis, many times faster than along a last axis of 3).
    corner_x, corner_y = corners[:, :, 0].T, corners[:, :, 1].T
    x0, y0 = corner_x[:, triangle], corner_y[:, triangle]
    x1, y1 = np.roll(corner_x, -1, axis=0)[:, triangle], np.roll(corner_y, -1, axis=0)[:, triangle]
    dx, dy = x1 - x0, y1 - y0
    level = dy == 0
    safe_dy = np.where(level, 1.0, dy)

    # The strip row <= y <= row + 1: each edge's clipped part, and its x extent.
    lo_y, hi_y = row, row + 1.0
    s_a, s_b = (lo_y - y0) / safe_dy, (hi_y - y0) / safe_dy
    s_lo = np.where(level, 0.0, np.maximum(np.minimum(s_a, s_b), 0.0))
    s_hi = np.where(level, 1.0, np.minimum(np.maximum(s_a, s_b), 1.0))
    crosses = np.where(level, (y0 >= lo_y) & (y0 <= hi_y), s_lo <= s_hi)
    x_lo, x_hi = x0 + s_lo * dx, x0 + s_hi * dx
    strip_min = np.where(crosses, np.minimum(x_lo, x_hi), np.inf).min(axis=0)
    strip_max = np.where(crosses, np.maximum(x_lo, x_hi), -np.inf).max(axis=0)
    touch_first = np.floor(strip_min)
    touch_last = np.maximum(np.ceil(strip_max) - 1, touch_first)

    # The centre line y = row + 0.5, by the top-left rule of GPU rasterisers: an edge crosses
    # it when its lower end is on or above the line and its upper end below, and a centre is
    # inside when it is on or right of the left crossing and left of the right one. Each edge is
    # evaluated from its upper end (smaller y), so the two triangles sharing it compute the same
    # crossing bit for bit, and a centre on it goes to exactly one of them.
    centre_y = row + 0.5
    swap = y1 < y0
    top_x, top_y = np.where(swap, x1, x0), np.where(swap, y1, y0)
    bottom_x, bottom_y = np.where(swap, x0, x1), np.where(swap, y0, y1)
    meets = (top_y <= centre_y) & (centre_y < bottom_y)
    with np.errstate(invalid="ignore", divide="ignore"):  # level edges never meet the line
        crossing = top_x + (centre_y - top_y) * ((bottom_x - top_x) / (bottom_y - top_y))
    cut_min = np.where(meets, crossing, np.inf).min(axis=0)
    cut_max = np.where(meets, crossing, -np.inf).max(axis=0)
    has_centres = ~flat[triangle] & (meets.sum(axis=0) == 2)
    centre_first = np.ceil(np.where(has_centres, cut_min, 0.0) - 0.5)
    centre_last = np.ceil(np.where(has_centres, cut_max, 0.0) - 0.5) - 1
    has_centres &= centre_first <= centre_last

    row_index = row.astype(np.int64)
    label = labels[triangle].astype(np.float64)
    touches, touch_labels, touch_squares = _claims(
        row_index, touch_first, touch_last, [np.ones_like(label), label, label * label], size
    )
    centres, centre_labels = _claims(
        row_index[has_centres],
        centre_first[has_centres],
        centre_last[has_centres],
        [np.ones(int(has_centres.sum())), label[has_centres]],
        size,
    )
    image = np.where(touches == 1, touch_labels, 0.0)
    several = np.nonzero(touches > 1)  # where triangles meet: along every edge inside a chart
    n, total = touches[several], touch_labels[several]
    image[several] = np.where(n * touch_squares[several] == total * total, total / n, 0.0)
    image = np.where(centres == 1, centre_labels, np.where(centres > 1, 0.0, image))
    covered = int(np.count_nonzero(centres))
    overlap = int(np.count_nonzero(centres > 1)) / covered if covered else 0.0
    return image.astype(np.int64), overlap


def _claims(
    row: np.ndarray, first: np.ndarray, last: np.ndarray, values: list[np.ndarray], size: int
) -> list[np.ndarray]:
    """For each of ``values`` (one number per run), its sum per texel over the runs (row,
    columns first..last) that cover the texel: size x size float64, exact while the sums of
    integers stay below 2^53."""
    first = np.clip(first, 0, size).astype(np.int64)
    last = np.clip(last, -1, size - 1).astype(np.int64)
    keep = first <= last
    # A spare column per row takes the ends of runs that stop at the map's edge.
    ends = np.concatenate([row[keep] * (size + 1) + first[keep], row[keep] * (size + 1) + last[keep] + 1])
    sums = []
    for value in values:
        steps = np.bincount(ends, np.concatenate([value[keep], -value[keep]]), size * (size + 1))
        sums.append(np.cumsum(steps.reshape(size, size + 1), axis=1)[:, :size])
    return sums


def _reach_out(labels: np.ndarray) -> np.ndarray:
    """Empty texels within :data:`EDGE_REACH_TEXELS` of a labelled one take the label of the
    nearest: the 8-neighbourhood, side neighbours (1 texel) before corner ones (1.41), ties in a
    fixed order."""
    padded = np.pad(labels, 1)
    height, width = labels.shape
    grown = labels.copy()
    empty = labels == 0
    # The nearest last, so that its label is the one left standing.
    for dy, dx in ((1, 1), (1, -1), (-1, 1), (-1, -1), (0, 1), (0, -1), (1, 0), (-1, 0)):
        neighbour = padded[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
        take = empty & (neighbour != 0)
        grown[take] = neighbour[take]
    return grown


def _distance_to_other_labels(labels: np.ndarray) -> np.ndarray:
    """For every texel, the distance from its centre to the nearest centre with another label,
    floored and capped at :data:`MAX_DISTANCE` (uint8).

    One Euclidean transform per *colour* rather than per label: labels that never touch (no
    texel of one beside, in the 4-neighbourhood, a texel of the other) can share a transform.
    That is exact: the nearest texel s of another label than t's has a 4-neighbour of t's label
    (the neighbour one step from s towards t is nearer t, so it has t's label), so s's label
    touches t's and has another colour: the nearest texel of another colour is s. Charts padded
    apart touch only the background, so an atlas needs two transforms (background, and all
    charts), each cropped to its colour's bounding box plus a ring of texels, which lie outside
    the colour.
    """
    size_y, size_x = labels.shape
    colours = _colours(labels)
    colour = colours[labels]
    result = np.full(labels.shape, MAX_DISTANCE, np.uint8)
    for value in range(int(colours.max()) + 1):
        members = colour == value
        if not members.any():
            continue
        rows, cols = np.flatnonzero(members.any(axis=1)), np.flatnonzero(members.any(axis=0))
        window = (
            slice(max(rows[0] - 1, 0), min(rows[-1] + 2, size_y)),
            slice(max(cols[0] - 1, 0), min(cols[-1] + 2, size_x)),
        )
        mask = members[window]
        if not mask.all():  # else nothing else lies in the image: the cap stands
            result[window][mask] = _floored_distance(mask)[mask]
    return result


def _floored_distance(mask: np.ndarray) -> np.ndarray:
    """Each texel's distance to the nearest texel outside ``mask``, floored, capped (uint8).

    From the nearest texel's index, in integers: the squared distance is exact, and float32's
    square root of an integer below 256² is below k exactly when the integer is below k².
    """
    from scipy import ndimage

    nearest = ndimage.distance_transform_edt(mask, return_distances=False, return_indices=True)
    rows = nearest[0] - np.arange(mask.shape[0], dtype=nearest.dtype)[:, None]
    cols = nearest[1] - np.arange(mask.shape[1], dtype=nearest.dtype)[None, :]
    squared = rows * rows
    squared += cols * cols
    np.minimum(squared, MAX_DISTANCE * MAX_DISTANCE + 2 * MAX_DISTANCE, out=squared)  # 256² - 1
    return np.sqrt(squared.astype(np.float32)).astype(np.uint8)


def _colours(labels: np.ndarray) -> np.ndarray:
    """A colour for each label value (indexed by label) such that 4-adjacent labels differ:
    background 0, charts that touch only the background 1, the rest greedily."""
    count = int(labels.max()) + 1
    found = []
    for one, other in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        between = (one != other) & (one != 0) & (other != 0)
        low, high = np.minimum(one[between], other[between]), np.maximum(one[between], other[between])
        found.append(low * count + high)
    codes = np.unique(np.concatenate(found))
    between_charts = np.column_stack([codes // count, codes % count])
    colour = np.ones(count, np.int64)
    colour[0] = 0
    if len(between_charts):
        neighbours: dict[int, list[int]] = {}
        for a, b in between_charts.tolist():
            neighbours.setdefault(a, []).append(b)
            neighbours.setdefault(b, []).append(a)
        for label in sorted(neighbours):
            taken = {int(colour[n]) for n in neighbours[label] if n < label} | {0}
            colour[label] = next(c for c in range(1, len(taken) + 2) if c not in taken)
    return colour
