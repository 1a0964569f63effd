"""A CPU reference for the march on any mesh, with either domain: the UV unit square, or the
fragment's own UV chart ("charts are walls", docs/rendering.md "Floors, engraving and charts").

Nothing here comes from the renderer. The mesh is read back from the written glTF (positions,
normals, the extrusion's UV set, triangles); each pixel's ray (the camera's, through the pixel's
centre) is intersected with the triangles in float64, which gives the visible triangle, the
world point and its barycentric weights, and with them the point's UV. The ray P - eye goes into
map space through a frame solved by this module from the mesh's positions and UVs:

- ``frames="triangle"``: each triangle's own exact dP/du, dP/dv (solved from its three corners,
  as tests/groundtruth.py's ``uv_frame`` does) and its winding's normal: the real solid under a
  flat face.
- ``frames="vertex"``: what docs/rendering.md ("The march") says the preview does on a smooth
  mesh: the triangles' derivatives averaged per vertex by area, the vertex's own normal, the
  frame inverted per vertex and its rows interpolated with the point's barycentric weights.
  On flat faces whose vertices are their own both are the same.

The ray is then sampled densely (every ``texel_step`` map texels along xy, and at least
``min_samples`` times over the depth), reading the shape nearest-texel (the map repeating), until
the first sample inside the shape, the floor (z = 1), or the domain's edge. With charts, a sample
has left the fragment's chart when it lies in none of that chart's triangles (exactly, point in
triangle, or within ``chart_margin`` UV of one): the chart is the triangles, not a raster. A
chart is a connected set of triangles sharing vertices (an unwrap gives each chart its own).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from extrutool.gltf.document import load_document, primitive_indices
from extrutool.gltf.extras import EXTRAS_KEY
from extrutool.gltf.nodes import scene_nodes

from .camera_math import CameraParameters, pixel_rays

#: What a pixel's ray meets first (:attr:`ChartCast.kind`).
NOTHING, TOP, WALL, RIM, FLOOR = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class Surface:
    """One triangle primitive in world space, with the UV set its extrusion reads."""

    positions: np.ndarray  # N x 3
    normals: np.ndarray  # N x 3, unit
    uvs: np.ndarray  # N x 2, glTF convention
    indices: np.ndarray  # M x 3

    @property
    def triangles(self) -> np.ndarray:
        """World-space corners, (3 M) x 3 (for tests/groundtruth.py's ``coverage``)."""
        return self.positions[self.indices].reshape(-1, 3)


def read_surface(path: str | Path) -> Surface:
    """The one primitive of the written asset at ``path``, node transform applied, with the UV
    set its material's extrusion reads (``texCoord`` in the extras)."""
    document = load_document(path)
    reader = document.reader()
    ((_, node, matrix),) = [entry for entry in scene_nodes(reader) if entry[1].mesh is not None]
    (primitive,) = document.gltf.meshes[node.mesh].primitives
    extras = document.gltf.materials[primitive.material].extras[EXTRAS_KEY]
    uv_set = extras["extrusionMap"]["texCoord"]
    positions = reader.accessor(primitive.attributes.POSITION, ("VEC3",)).astype(np.float64)
    normals = reader.accessor(primitive.attributes.NORMAL, ("VEC3",)).astype(np.float64)
    uvs = reader.accessor(getattr(primitive.attributes, f"TEXCOORD_{uv_set}"), ("VEC2",)).astype(np.float64)
    linear = matrix[:3, :3]
    normals = normals @ np.linalg.inv(linear)  # normals are covectors: the inverse transpose
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Surface(
        positions=positions @ linear.T + matrix[:3, 3],
        normals=normals,
        uvs=uvs,
        indices=primitive_indices(document, primitive, "reference"),
    )


def triangle_charts(surface: Surface) -> np.ndarray:
    """Each triangle's chart (0, 1, ...): the connected components of triangles sharing a vertex."""
    indices = surface.indices
    count = len(surface.uvs)
    rows = indices.reshape(-1)
    cols = np.repeat(indices[:, 0], 3)  # every corner linked to its triangle's first corner
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(count, count))
    _, component = connected_components(graph, directed=False)
    _, chart = np.unique(component[indices[:, 0]], return_inverse=True)
    return chart.reshape(-1)


def triangle_frames(surface: Surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle: dP/du, dP/dv (M x 3 each, solved from the corners: P = O + u A + v B on the
    face) and the unit normal of its winding."""
    p = surface.positions[surface.indices]
    t = surface.uvs[surface.indices]
    uv_edges = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=1)  # M x 2 (edges) x 2 (du, dv)
    world_edges = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=1)  # M x 2 x 3
    per_uv = np.linalg.solve(uv_edges, world_edges)  # rows: A (per unit u), B (per unit v)
    normal = np.cross(world_edges[:, 0], world_edges[:, 1])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return per_uv[:, 0], per_uv[:, 1], normal


def _to_map(dpdu: np.ndarray, dpdv: np.ndarray, normal: np.ndarray, depth: float, tiles: np.ndarray) -> np.ndarray:
    """Rows of world-to-map (K x 3 x 3) of frames with columns dP/du / tiles.u, dP/dv / tiles.v and
    -normal * depth."""
    frame = np.stack([dpdu / tiles[0], dpdv / tiles[1], -normal * depth], axis=2)
    return np.linalg.inv(frame)


@dataclass(frozen=True)
class ChartCast:
    """Per pixel (row 0 at the top): whether the ray meets the surface, its triangle (-1: none),
    what it meets first below it (:data:`NOTHING` ... :data:`FLOOR`), the map-space depth z of
    that (0 on the surface to 1 at the extrusion's depth; NaN for nothing), and how many map
    texels the ray moves along the surface per unit of z (to turn a distance along the ray into
    depth)."""

    surface: np.ndarray
    triangle: np.ndarray
    kind: np.ndarray
    depth: np.ndarray
    texels_per_depth: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        """The ray meets the shape (its top or a wall) inside its domain: drawn without a floor."""
        return (self.kind == TOP) | (self.kind == WALL)


def cast(
    surface: Surface,
    shape: np.ndarray,
    camera: CameraParameters,
    size: tuple[int, int],
    *,
    depth: float,
    tiles: tuple[float, float] = (1.0, 1.0),
    charts: np.ndarray | None = None,
    chart_margin: float = 0.0,
    frames: str = "triangle",
    texel_step: float = 0.05,
    min_samples: int = 400,
    max_samples: int = 40000,
) -> ChartCast:
    """Cast every pixel of ``camera``'s ``size`` view of ``surface`` through the extrusion of
    ``shape`` (the map's bool H x W shape, row 0 at v = 0) at ``depth`` (scene units), repeated
    ``tiles`` times over the UV square. ``charts`` (each triangle's chart, from
    :func:`triangle_charts`) makes the fragment's chart the domain, grown by ``chart_margin``
    (UV units); without it the domain is the UV unit square holding the fragment."""
    if frames not in ("triangle", "vertex"):
        raise ValueError(f"frames must be 'triangle' or 'vertex', got {frames!r}")
    width, height = size
    tiles_array = np.asarray(tiles, np.float64)
    eye, directions = pixel_rays(camera, size)
    directions = directions.reshape(-1, 3)
    corners = np.ascontiguousarray(surface.positions[surface.indices])
    triangle, weights = _intersect(corners, np.asarray(eye, np.float64), directions)
    covered = triangle >= 0
    chosen = triangle[covered]
    w = weights[covered]
    world = np.einsum("pk,pkd->pd", w, corners[chosen])
    uv = np.einsum("pk,pkd->pd", w, surface.uvs[surface.indices[chosen]])
    dpdu, dpdv, normal = triangle_frames(surface)
    if frames == "triangle":
        rows = _to_map(dpdu, dpdv, normal, depth, tiles_array)[chosen]
    else:
        rows_per_vertex = _to_map(*_vertex_derivatives(surface, dpdu, dpdv), surface.normals, depth, tiles_array)
        rows = np.einsum("pk,pkij->pij", w, rows_per_vertex[surface.indices[chosen]])
    ray = np.einsum("pij,pj->pi", rows, world - eye)

    if charts is None:
        own = np.full(len(chosen), -1, np.int64)
        chart_of = np.zeros(len(corners), np.int64)
        cell_start, cell_triangles = np.zeros(2, np.int64), np.zeros(0, np.int64)
    else:
        chart_of = np.asarray(charts, np.int64)
        own = chart_of[chosen]
        cell_start, cell_triangles = _uv_grid(surface, chart_margin)
    uv_corners = np.ascontiguousarray(surface.uvs[surface.indices])
    kind, z = _march(
        np.ascontiguousarray(uv * tiles_array),
        np.ascontiguousarray(ray),
        np.floor(uv) * tiles_array,
        tiles_array,
        np.ascontiguousarray(shape, np.bool_),
        own,
        chart_of,
        uv_corners,
        cell_start,
        cell_triangles,
        float(chart_margin),
        float(texel_step),
        int(min_samples),
        int(max_samples),
    )
    texel_speed = np.hypot(ray[:, 0] * shape.shape[1], ray[:, 1] * shape.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        per_depth = np.where(ray[:, 2] > 0, texel_speed / ray[:, 2], np.inf)

    def image(values: np.ndarray, fill: float | int, dtype: type) -> np.ndarray:
        out = np.full(width * height, fill, dtype)
        out[covered] = values
        return out.reshape(height, width)

    return ChartCast(
        surface=covered.reshape(height, width),
        triangle=triangle.reshape(height, width),
        kind=image(kind, NOTHING, np.int8),
        depth=image(z, np.nan, np.float64),
        texels_per_depth=image(per_depth, np.nan, np.float64),
    )


def _vertex_derivatives(surface: Surface, dpdu: np.ndarray, dpdv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's dP/du and dP/dv: its triangles' own, averaged by their world area."""
    p = surface.positions[surface.indices]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    count = len(surface.positions)
    sums = np.zeros((2, count, 3))
    total = np.zeros(count)
    for corner in range(3):
        vertex = surface.indices[:, corner]
        np.add.at(sums[0], vertex, dpdu * area[:, None])
        np.add.at(sums[1], vertex, dpdv * area[:, None])
        np.add.at(total, vertex, area)
    return sums[0] / total[:, None], sums[1] / total[:, None]


#: Cells per side of the grid over the UV square that lists the triangles near each cell.
_GRID = 128


def _uv_grid(surface: Surface, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """For each cell of a _GRID x _GRID grid over the UV unit square, the triangles whose UV box
    (grown by ``margin``) meets it: CSR (start offsets, triangle numbers)."""
    corners = surface.uvs[surface.indices]
    low = np.clip(np.floor((corners.min(axis=1) - margin) * _GRID), 0, _GRID - 1).astype(np.int64)
    high = np.clip(np.floor((corners.max(axis=1) + margin) * _GRID), 0, _GRID - 1).astype(np.int64)
    cells, owners = [], []
    for number, (lo, hi) in enumerate(zip(low, high, strict=True)):
        cols, rows = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        cells.append((rows * _GRID + cols).reshape(-1))
        owners.append(np.full(cells[-1].size, number))
    cell = np.concatenate(cells)
    owner = np.concatenate(owners)
    order = np.argsort(cell, kind="stable")
    start = np.zeros(_GRID * _GRID + 1, np.int64)
    np.cumsum(np.bincount(cell, minlength=_GRID * _GRID), out=start[1:])
    return start, owner[order].astype(np.int64)


@numba.njit(cache=True, parallel=True)
def _intersect(corners: np.ndarray, eye: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest front-facing (counter-clockwise seen from the eye) triangle along each ray, and
    the point's barycentric weights there (Moller-Trumbore, float64); -1 where none."""
    count = directions.shape[0]
    found = np.full(count, -1, np.int64)
    weights = np.zeros((count, 3))
    for ray in numba.prange(count):
        dx, dy, dz = directions[ray, 0], directions[ray, 1], directions[ray, 2]
        nearest = np.inf
        for t in range(corners.shape[0]):
            ax, ay, az = corners[t, 0, 0], corners[t, 0, 1], corners[t, 0, 2]
            e1x, e1y, e1z = corners[t, 1, 0] - ax, corners[t, 1, 1] - ay, corners[t, 1, 2] - az
            e2x, e2y, e2z = corners[t, 2, 0] - ax, corners[t, 2, 1] - ay, corners[t, 2, 2] - az
            hx, hy, hz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x  # d x e2
            det = e1x * hx + e1y * hy + e1z * hz  # = -(e1 x e2) . d: positive when the face faces the eye
            if det <= 0.0:
                continue  # back-facing or edge-on: culled, as the preview culls single-sided faces
            sx, sy, sz = eye[0] - ax, eye[1] - ay, eye[2] - az
            u = (sx * hx + sy * hy + sz * hz) / det
            if u < 0.0 or u > 1.0:
                continue
            qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x  # s x e1
            v = (dx * qx + dy * qy + dz * qz) / det
            if v < 0.0 or u + v > 1.0:
                continue
            along = (e2x * qx + e2y * qy + e2z * qz) / det
            if 0.0 < along < nearest:
                nearest = along
                found[ray] = t
                weights[ray, 0], weights[ray, 1], weights[ray, 2] = 1.0 - u - v, u, v
    return found, weights


@numba.njit(cache=True)
def _near_triangle(qx: float, qy: float, corners: np.ndarray, margin: float) -> bool:
    """Whether the UV point (qx, qy) lies in the triangle ``corners`` (3 x 2) or within
    ``margin`` of it."""
    inside_ccw, inside_cw = True, True
    for k in range(3):
        ax, ay = corners[k, 0], corners[k, 1]
        bx, by = corners[(k + 1) % 3, 0], corners[(k + 1) % 3, 1]
        side = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
        inside_ccw &= side >= -1e-12
        inside_cw &= side <= 1e-12
    if inside_ccw or inside_cw:
        return True
    if margin <= 0.0:
        return False
    for k in range(3):
        ax, ay = corners[k, 0], corners[k, 1]
        ex, ey = corners[(k + 1) % 3, 0] - ax, corners[(k + 1) % 3, 1] - ay
        length2 = ex * ex + ey * ey
        along = 0.0 if length2 == 0.0 else ((qx - ax) * ex + (qy - ay) * ey) / length2
        along = min(max(along, 0.0), 1.0)
        dx, dy = qx - ax - along * ex, qy - ay - along * ey
        if dx * dx + dy * dy <= margin * margin:
            return True
    return False


@numba.njit(cache=True)
def _chart_triangle(
    qx: float,
    qy: float,
    chart: int,
    last: int,
    chart_of: np.ndarray,
    uv_corners: np.ndarray,
    cell_start: np.ndarray,
    cell_triangles: np.ndarray,
    margin: float,
) -> int:
    """A triangle of ``chart`` that the UV point (qx, qy) lies in (or within ``margin`` of),
    ``last`` tried first (successive samples mostly lie in one triangle); -1 where there is none."""
    if last >= 0 and _near_triangle(qx, qy, uv_corners[last], margin):
        return last
    if qx < -margin or qy < -margin or qx > 1.0 + margin or qy > 1.0 + margin:
        return -1
    col = min(max(int(np.floor(qx * _GRID)), 0), _GRID - 1)
    row = min(max(int(np.floor(qy * _GRID)), 0), _GRID - 1)
    cell = row * _GRID + col
    for k in range(cell_start[cell], cell_start[cell + 1]):
        t = cell_triangles[k]
        if t != last and chart_of[t] == chart and _near_triangle(qx, qy, uv_corners[t], margin):
            return t
    return -1


@numba.njit(cache=True, parallel=True)
def _march(
    origins: np.ndarray,
    rays: np.ndarray,
    domain_lo: np.ndarray,
    tiles: np.ndarray,
    shape: np.ndarray,
    own: np.ndarray,
    chart_of: np.ndarray,
    uv_corners: np.ndarray,
    cell_start: np.ndarray,
    cell_triangles: np.ndarray,
    margin: float,
    texel_step: float,
    min_samples: int,
    max_samples: int,
) -> tuple[np.ndarray, np.ndarray]:
    """What each ray (map space: origin at z = 0, direction) meets first, and the depth there."""
    count = origins.shape[0]
    height, width = shape.shape
    kind = np.zeros(count, np.int8)
    depth = np.full(count, np.nan)
    for i in numba.prange(count):
        rx, ry, rz = rays[i, 0], rays[i, 1], rays[i, 2]
        if rz <= 0.0:
            # Along or away from the surface (a smooth normal turned from the eye near a
            # silhouette): the ray meets the shape's top where it enters on a shape texel, else it
            # never enters the volume; with a floor, every pixel of the surface is drawn.
            tx = min(int((origins[i, 0] - np.floor(origins[i, 0])) * width), width - 1)
            ty = min(int((origins[i, 1] - np.floor(origins[i, 1])) * height), height - 1)
            kind[i], depth[i] = (TOP, 0.0) if shape[ty, tx] else (FLOOR, 1.0)
            continue
        s_floor = 1.0 / rz
        s_box = np.inf  # where the ray leaves its UV square
        for axis, r in ((0, rx), (1, ry)):
            if r > 0.0:
                s_box = min(s_box, (domain_lo[i, axis] + tiles[axis] - origins[i, axis]) / r)
            elif r < 0.0:
                s_box = min(s_box, (domain_lo[i, axis] - origins[i, axis]) / r)
        texels = np.hypot(rx * width, ry * height) * s_floor
        n = int(min(max(np.ceil(texels / texel_step), min_samples), max_samples))
        kind[i], depth[i] = FLOOR, 1.0
        last = -1
        for k in range(n + 1):
            s = s_floor * k / n
            if s > s_box:
                kind[i], depth[i] = RIM, s_box * rz
                break
            px, py = origins[i, 0] + s * rx, origins[i, 1] + s * ry
            if own[i] >= 0:
                last = _chart_triangle(
                    px / tiles[0], py / tiles[1], own[i], last, chart_of, uv_corners, cell_start, cell_triangles, margin
                )
                if last < 0:
                    kind[i], depth[i] = RIM, s * rz
                    break
            tx = min(int((px - np.floor(px)) * width), width - 1)
            ty = min(int((py - np.floor(py)) * height), height - 1)
            if shape[ty, tx]:
                kind[i], depth[i] = (TOP if k == 0 else WALL), k / n
                break
    return kind, depth
