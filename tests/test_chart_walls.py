"""Charts are walls, rendered (docs/rendering.md, "Floors, engraving and charts"): on an unwrapped
atlas a view ray that leaves its fragment's chart has left its domain, so no other chart's part of
the map shows along a chart's edges, and with a floor it meets the rim there.

Ground truth is tests/chart_reference.py's CPU cast: the mesh read back from the written asset,
each pixel's ray intersected with its triangles, taken into map space by frames solved from the
mesh's positions and UVs, and sampled densely through the shape, the domain being the triangles of
the fragment's own chart. The chart map the preview reads is only as exact as its texels: a
chart's texels reach up to :data:`CHART_REACH` beyond its triangles. So every image is held
between two casts: a strict one (the chart is its triangles) and a lenient one (grown by that
reach). A pixel the preview draws where even the lenient cast meets nothing is a stray wall; one it
leaves see-through where the strict cast meets the shape is a hole.

Where the chart map is left out (``apply(..., charts="off")``) the same images show the other
charts' walls again, so each test can fail. A map magnified on a close view (texel-corner skips)
is tests/test_render.py's test_magnified_texels_skip_no_corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import trimesh

import extrutool
from extrutool.baking.charts import CHART_MAP_SIZE, EDGE_REACH_TEXELS
from extrutool.core.camera import Camera, orbit
from extrutool.extrude.apply import ExtrudedAsset
from extrutool.gltf.document import load_document
from extrutool.render import programs
from extrutool.unwrap.unwrap import unwrap_document

from . import chart_reference
from .chart_reference import RIM, ChartCast, Surface
from .groundtruth import coverage

SIZE = (200, 200)

#: How far (UV) beyond its triangles a chart's texels in the chart map may reach: a texel the
#: triangles touch lies within a texel's diagonal of them, and the reach adds the texels whose
#: centres are within EDGE_REACH_TEXELS of a labelled one's, so half a diagonal on either side.
CHART_REACH = (EDGE_REACH_TEXELS + math.sqrt(2.0)) / CHART_MAP_SIZE

#: Rays the dense cast samples past a texel's corner by less than its step (0.05 texel): the
#: preview's texel walk meets them (checked once with a 0.002-texel cast), the cast does not.
SAMPLING_SLACK = 3


@dataclass(frozen=True)
class Extruded:
    """One unwrapped mesh with an extrusion, written with and without its chart map."""

    with_charts: Path
    without_charts: Path
    surface: Surface
    charts: np.ndarray  # each triangle's chart
    shape: np.ndarray  # the map's shape, as the asset ships it (8-bit)
    depth: float
    tiles: tuple[float, float]

    def casts(self, camera: Camera, *, frames: str = "triangle") -> tuple[ChartCast, ChartCast]:
        """The strict and the lenient chart-domain cast of ``camera``'s view."""
        common = dict(depth=self.depth, tiles=self.tiles, charts=self.charts, frames=frames)
        strict = chart_reference.cast(self.surface, self.shape, camera, SIZE, **common)
        lenient = chart_reference.cast(self.surface, self.shape, camera, SIZE, chart_margin=CHART_REACH, **common)
        return strict, lenient


def _unwrapped(mesh: trimesh.Trimesh, folder: Path, name: str) -> tuple[Path, int]:
    """``mesh`` written as glTF and unwrapped by extrutool (xatlas); the file and its chart count."""
    source = folder / f"{name}.glb"
    mesh.export(source)
    document = load_document(source)
    (report,) = unwrap_document(document)
    unwrapped = folder / f"{name}-uv.glb"
    document.save(unwrapped)
    return unwrapped, report.charts


def _extruded(folder: Path, mesh: trimesh.Trimesh, name: str, emap, **apply_options) -> Extruded:
    unwrapped, chart_count = _unwrapped(mesh, folder, name)
    paths = {}
    for charts in ("auto", "off"):
        asset: ExtrudedAsset = extrutool.apply(unwrapped, emap, charts=charts, **apply_options)
        paths[charts] = extrutool.save_asset(asset, folder / f"{name}-charts-{charts}.glb")
    surface = chart_reference.read_surface(paths["auto"])
    charts = chart_reference.triangle_charts(surface)
    assert charts.max() + 1 == chart_count >= 6  # the test's own charts are xatlas's
    return Extruded(
        with_charts=paths["auto"],
        without_charts=paths["off"],
        surface=surface,
        charts=charts,
        shape=emap.to_rgba(8)[..., 3] >= 128,
        depth=apply_options["depth"],
        tiles=apply_options.get("tiles", (1.0, 1.0)),
    )


def _ring(size: int = 512) -> np.ndarray:
    y, x = np.mgrid[0:size, 0:size] + 0.5
    radius = np.hypot(x - size / 2, y - size / 2)
    return (radius > size * 0.30) & (radius < size * 0.42)


def _bricks(size: int = 128, width: int = 64, height: int = 32) -> np.ndarray:
    """Bricks with 2-texel mortar, rows staggered by half a brick; the mortar straddles the
    image's edges, so it tiles."""
    y, x = np.mgrid[0:size, 0:size]
    x = x - (y // height) % 2 * (width // 2)
    mortar = (y % height == 0) | (y % height == height - 1) | (x % width == 0) | (x % width == width - 1)
    return ~mortar


CUBE_BOUNDS = np.array([[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]])


def _cube_views(names: tuple[str, ...]) -> dict[str, Camera]:
    """Orbit views of the unit cube, and views along its edges, where faces graze and rays run
    far across a chart: nearly along the z edges (the four side faces edge-on), along the
    diagonal towards the edge x = y, and low along the x edges."""
    views = dict(orbit(CUBE_BOUNDS, 3))
    along = {
        "along-z-edges": ((0.22, 0.17, 1.0), (0.0, 1.0, 0.0)),
        "towards-xy-edge": ((1.0, 1.0, 0.12), (0.0, 0.0, 1.0)),
    }
    along["along-x-edges"] = ((1.0, 0.25, 0.35), (0.0, 1.0, 0.0))
    for name, (direction, up) in along.items():
        unit = np.asarray(direction) / np.linalg.norm(direction)
        views[name] = Camera(tuple(map(float, 3.2 * unit)), (0.0, 0.0, 0.0), up, 35.0)
    return {name: views[name].with_clip_planes(CUBE_BOUNDS) for name in names}


@pytest.fixture(scope="module")
def ring_cube(tmp_path_factory) -> Extruded:
    """A ring map on a unit cube that xatlas unwrapped into six charts."""
    folder = tmp_path_factory.mktemp("ring-cube")
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return _extruded(folder, box, "cube", extrutool.bake(_ring()), depth=0.05)


@pytest.fixture(scope="module")
def floored_cube(tmp_path_factory) -> Extruded:
    folder = tmp_path_factory.mktemp("floored-cube")
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return _extruded(folder, box, "cube", extrutool.bake(_ring()), depth=0.05, floor=True)


@pytest.fixture(scope="module")
def brick_capsule(tmp_path_factory) -> Extruded:
    """Bricks tiled 8 x 8 on an unwrapped capsule (a revolved, curved surface)."""
    folder = tmp_path_factory.mktemp("brick-capsule")
    capsule = trimesh.creation.capsule(height=1.2, radius=0.35, count=[32, 32])
    emap = extrutool.bake(_bricks(), tileable=True)
    return _extruded(folder, capsule, "capsule", emap, depth=0.02, tiles=(8.0, 8.0))


def _stray_and_holes(drawn: np.ndarray, strict: ChartCast, lenient: ChartCast) -> tuple[int, int]:
    """(pixels drawn where even the lenient cast meets nothing, pixels see-through where the
    strict cast meets the shape)."""
    return int(np.count_nonzero(drawn & ~lenient.hit)), int(np.count_nonzero(~drawn & strict.hit))


def test_no_wall_of_another_chart_shows_along_an_unwrapped_cubes_edges(gl, ring_cube):
    """Issue 17's dashes along a cube's edges (243 pixels at 400 x 400, from the padding and
    other charts' parts of the map) are gone: the preview draws what the chart-domain cast meets,
    in orbit views and views along the edges. Without the chart map they come back."""
    views = _cube_views(("orbit-000", "orbit-001", "orbit-002", "along-z-edges", "towards-xy-edge", "along-x-edges"))
    stray_without_charts = 0
    for name, camera in views.items():
        strict, lenient = ring_cube.casts(camera)
        assert np.count_nonzero(strict.kind == RIM) > 500, name  # many rays leave their chart here
        drawn = extrutool.preview(ring_cube.with_charts, size=SIZE, camera=camera)[..., 3] > 0
        stray, holes = _stray_and_holes(drawn, strict, lenient)
        assert stray <= SAMPLING_SLACK and holes <= SAMPLING_SLACK, (name, stray, holes)  # measured 0-2 and 0
        drawn = extrutool.preview(ring_cube.without_charts, size=SIZE, camera=camera)[..., 3] > 0
        stray_without_charts += _stray_and_holes(drawn, strict, lenient)[0]
    assert stray_without_charts > 200  # 286 measured: the walls of other charts


def _views_round_the_capsule() -> dict[str, Camera]:
    """Close oblique views of the capsule's side (its axis is z), 0.6 m from the surface, where a
    mortar line is a few pixels wide and chart seams are in view."""
    views = {}
    for azimuth, height in ((45.0, 0.0), (225.0, 0.0), (0.0, 0.75)):
        a = math.radians(azimuth)
        out, side = np.array([math.cos(a), math.sin(a), 0.0]), np.array([-math.sin(a), math.cos(a), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        target = 0.35 * out + height * up
        tilt = math.radians(55.0)
        direction = out * math.cos(tilt) + math.sin(tilt) * (0.8 * side + (0.6 if height else -0.18) * up)
        eye = target + 0.6 * direction / np.linalg.norm(direction)
        views[f"azimuth-{azimuth:g}"] = Camera(tuple(eye), tuple(target), (0.0, 0.0, 1.0), 30.0, near=0.05, far=5.0)
    return views


def test_bricks_on_a_curved_unwrapped_surface_show_no_pinholes_and_no_stray_walls(gl, brick_capsule, monkeypatch):
    """Issue 17's see-through pinholes at mortar crossings: with shadows on, no pixel is
    see-through where the ray meets a brick, and none is drawn where it meets nothing. The
    capsule's normals are smooth, so the cast uses the docs' per-vertex frames (its own, from
    the triangles' exact derivatives); each triangle's own frame differs from them by enough to
    move 3-35 pixels of each view."""
    views = _views_round_the_capsule()
    stray_without_charts = 0
    for name, camera in views.items():
        strict, lenient = brick_capsule.casts(camera, frames="vertex")
        assert np.count_nonzero(strict.surface & ~strict.hit) > 100, name  # the mortar is open
        assert np.count_nonzero(strict.kind == RIM) > 0, name  # a chart seam is in view
        drawn = extrutool.preview(brick_capsule.with_charts, size=SIZE, camera=camera, shadows=True)[..., 3] > 0
        stray, holes = _stray_and_holes(drawn, strict, lenient)
        assert stray <= SAMPLING_SLACK and holes <= SAMPLING_SLACK, (name, stray, holes)  # measured 0 and 0
        drawn = extrutool.preview(brick_capsule.without_charts, size=SIZE, camera=camera, shadows=True)[..., 3] > 0
        stray_without_charts += _stray_and_holes(drawn, strict, lenient)[0]
    assert stray_without_charts > 3 * SAMPLING_SLACK  # 36 measured: other charts' bricks at the seams

    # The holes count can fail: a march that reads the chart map at the point in map units
    # (forgetting the tiles) leaves its chart at once and sees through the bricks.
    original = programs.shader_source.__wrapped__

    def forgetting_the_tiles(name: str) -> str:
        source = original(name)
        right = "ChartTexel here = chart_at(p.xy / u_tiles - chart_square);"
        return source.replace(right, "ChartTexel here = chart_at(p.xy - chart_square);") if right in source else source

    monkeypatch.setattr(programs, "shader_source", forgetting_the_tiles)
    monkeypatch.setattr(gl, "_extrutool_programs", programs.ProgramCache(gl), raising=False)
    camera = views["azimuth-45"]
    strict, lenient = brick_capsule.casts(camera, frames="vertex")
    drawn = extrutool.preview(brick_capsule.with_charts, size=SIZE, camera=camera, shadows=True)[..., 3] > 0
    assert _stray_and_holes(drawn, strict, lenient)[1] > 1000


def _depth_mismatches(depth: np.ndarray, strict: ChartCast, lenient: ChartCast, where: np.ndarray) -> np.ndarray:
    """Pixels of ``where`` whose depth (0 top to 1 floor) is not what either cast meets first, to
    3 texels along the ray (where the chart map's edge lies and the march's last step before it)
    and 0.01; where the strict cast meets the rim, anything up to the lenient cast's depth too."""
    tolerance = 0.01 + 3.0 / strict.texels_per_depth
    near = (np.abs(depth - strict.depth) <= tolerance) | (np.abs(depth - lenient.depth) <= tolerance)
    between = (strict.kind == RIM) & (depth >= strict.depth - tolerance) & (depth <= lenient.depth + tolerance)
    return where & ~(near | between)


def test_a_floor_on_an_unwrapped_cube_covers_its_silhouette_and_meets_the_rim_at_chart_edges(gl, floored_cube):
    """With a floor every pixel of the surface is drawn, and nothing else: the cube's own
    silhouette, exactly. Where a ray leaves its chart it meets the rim there, not another
    chart's walls: the depth of every pixel is that of the top, wall, rim or floor the cast
    meets first. Without the chart map the rays run on into other charts."""
    views = _cube_views(("orbit-000", "orbit-001", "along-z-edges", "along-x-edges"))
    mismatched_without_charts = 0
    for name, camera in views.items():
        silhouette = coverage(floored_cube.surface.triangles, camera, SIZE)
        strict, lenient = floored_cube.casts(camera)
        assert np.count_nonzero(strict.kind == RIM) > 500, name
        stats = extrutool.preview_stats(floored_cube.with_charts, size=SIZE, camera=camera)
        np.testing.assert_array_equal(stats.image[..., 3] > 0, silhouette, err_msg=name)
        mismatched = _depth_mismatches(stats.hit_depth, strict, lenient, silhouette & strict.surface)
        assert np.count_nonzero(mismatched) <= SAMPLING_SLACK, (name, np.count_nonzero(mismatched))  # 0-1 measured
        stats = extrutool.preview_stats(floored_cube.without_charts, size=SIZE, camera=camera)
        # Even so no pixel is lost: rays that run far along the UV square and meet something
        # past the far plane are drawn there (187 pixels of along-z-edges were dropped before).
        np.testing.assert_array_equal(stats.image[..., 3] > 0, silhouette, err_msg=f"{name}, without charts")
        mismatched = _depth_mismatches(stats.hit_depth, strict, lenient, silhouette & strict.surface)
        mismatched_without_charts += int(np.count_nonzero(mismatched))
    assert mismatched_without_charts > 1000  # 2292 measured
