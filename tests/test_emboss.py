"""Emboss and engrave (``apply --floor``, ``bake --invert``) against real geometry.

The shape sheet's polygons (or, engraved, the unit square less them) are extruded up from a
floor at ``depth`` under a tilted 2 m x 1 m quad, with the floor's rim on the quad's edges, and
rasterised with the same camera. From 0 to 80 degrees off the normal:
- coverage is the quad's own, exactly (a floor leaves no holes);
- the depth of what each pixel shows is within 1% of ``depth`` of the real one on at least 99.5%
  of the pixels;
- normals are within 5 degrees of the real ones on at least 99% of the wall and floor pixels.

Depth is compared with the shape the map holds exactly (the union of its shape texels' squares):
walls seen nearly edge-on change depth across a pixel, so the bake's half-texel rounding of a smooth
outline alone would move their depths by more than 1%. Normals are compared with the smooth outline
itself, which the stored gradient describes, on the pixels where the two outlines show the same
point and away from the real geometry's creases (where a pixel centre falls on the wall or the floor
by a fraction of a pixel, as at silhouettes). The shape is anti-aliased, as users' shape images are,
so the bake measures distances to the outline itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera
from extrutool.demo import builtin

from .groundtruth import (
    complement,
    coverage,
    extruded_solid,
    mesh_triangles,
    sunken_floor,
    texel_polygons,
    uv_frame,
    visible_depths,
    visible_normals,
)

QUAD_WIDTH, QUAD_HEIGHT, DEPTH = 2.0, 1.0, 0.1
MAP_SIZE = 1024
IMAGE_SIZE = (320, 320)
DEPTH_TOLERANCE = 0.01  # of depth
#: Pixels whose depth is within the tolerance: measured 0.9967-1.0, the least at 80 degrees.
DEPTH_SHARE = 0.995
NORMAL_TOLERANCE_DEG = 5.0
#: Walls and floor within NORMAL_TOLERANCE_DEG: measured 0.9993-1.0 over both reliefs and all views.
NORMAL_SHARE = 0.998
#: Their mean angle to the real normals: measured 0.07-0.62 degrees (the most at 80 degrees).
#: Wall normals turned 1 degree about the surface normal keep every share above but average
#: 0.96-1.02 degrees at 70 and 80 degrees.
MEAN_NORMAL_DEG = 0.8
VIEWS = [(0.0, 0.0), (30.0, 40.0), (55.0, 200.0), (70.0, 320.0), (80.0, 110.0)]


def _rotation() -> np.ndarray:
    a, b = math.radians(30.0), math.radians(-55.0)
    yaw = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    pitch = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    return yaw @ pitch


ROTATION = _rotation()
TRANSLATION = np.array([-0.2, 0.3, 0.1])


def _antialiased(polygons, size: int, samples: int = 4) -> np.ndarray:
    """Coverage of each texel by the polygons, from samples x samples points: an anti-aliased
    shape image, as users draw them (``bake`` then measures distances to the outline itself)."""
    fine = builtin.rasterize(polygons, size * samples, size * samples)
    return fine.reshape(size, samples, size, samples).mean(axis=(1, 3)).astype(np.float32)


def _setup(folder, invert: bool):
    polygons = builtin.shape_sheet()
    mask = _antialiased(polygons, MAP_SIZE)
    place = np.eye(4)
    place[:3, :3], place[:3, 3] = ROTATION, TRANSLATION
    quad = builtin.quad(QUAD_WIDTH, QUAD_HEIGHT).transformed(place)
    path = folder / ("engraved.glb" if invert else "embossed.glb")
    emap = extrutool.bake(mask, invert=invert)
    extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH, floor=True), path)
    face = quad.indices[0]
    frame = uv_frame(quad.positions[face], quad.uvs[face], DEPTH)
    standing = complement(polygons) if invert else polygons
    held = texel_polygons(emap.shape)  # the shape (or its complement) exactly as the map holds it
    floor = sunken_floor(frame)
    smooth = np.concatenate([mesh_triangles(extruded_solid(standing, frame)), floor])
    exact = np.concatenate([mesh_triangles(extruded_solid(held, frame)), floor])
    footprint = quad.positions[quad.indices].reshape(-1, 3)
    return path, (exact, smooth), footprint, frame


@pytest.fixture(scope="module", params=[False, True], ids=["emboss", "engrave"])
def relief(request, tmp_path_factory):
    return _setup(tmp_path_factory.mktemp("relief"), request.param)


def _camera(theta: float, phi: float) -> Camera:
    t, p = math.radians(theta), math.radians(phi)
    local = np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
    eye = TRANSLATION + ROTATION @ local * 3.0
    up = ROTATION @ np.array([0.0, 1.0, 0.0])
    return Camera(tuple(eye), tuple(TRANSLATION), tuple(up), fov_deg=42.0, near=0.5, far=10.0)


def _creases(normals: np.ndarray) -> np.ndarray:
    """Pixels next to an edge of the real geometry (where its normal turns by more than the
    tolerance between neighbours): whether a pixel centre there falls on the wall or the floor
    is a matter of a fraction of a pixel, as at silhouettes."""
    filled = np.nan_to_num(normals)
    cos = math.cos(math.radians(NORMAL_TOLERANCE_DEG))
    turn = np.zeros(normals.shape[:2], bool)
    down = np.sum(filled[1:] * filled[:-1], axis=-1) < cos
    across = np.sum(filled[:, 1:] * filled[:, :-1], axis=-1) < cos
    turn[1:] |= down
    turn[:-1] |= down
    turn[:, 1:] |= across
    turn[:, :-1] |= across
    return turn


def _ids(views):
    return [f"{t:g}deg-az{p:g}" for t, p in views]


@pytest.mark.parametrize(("theta", "phi"), VIEWS, ids=_ids(VIEWS))
def test_floor_matches_real_geometry(gl, relief, theta, phi):
    path, (exact, smooth), footprint, frame = relief
    camera = _camera(theta, phi)
    stats = extrutool.preview_stats(path, size=IMAGE_SIZE, camera=camera)
    drawn = stats.image[..., 3] > 0
    inside = coverage(footprint, camera, IMAGE_SIZE)
    assert inside.sum() > 5000
    assert np.array_equal(drawn, inside), (
        f"{np.count_nonzero(inside & ~drawn)} holes, {np.count_nonzero(drawn & ~inside)} pixels outside the surface"
    )
    truth_depth = visible_depths(exact, camera, IMAGE_SIZE, frame)
    both = inside & np.isfinite(truth_depth)
    assert both.sum() >= 0.99 * inside.sum(), "the real geometry must cover the surface too"
    close = np.abs(stats.hit_depth[both] - truth_depth[both]) <= DEPTH_TOLERANCE
    assert close.mean() >= DEPTH_SHARE, f"depth right on {close.mean():.4f} of the pixels"
    floor_pixels = both & (truth_depth > 1.0 - DEPTH_TOLERANCE)
    assert theta > 60.0 or floor_pixels.sum() > 300, "the view must show the floor"

    normals_view = extrutool.preview(path, size=IMAGE_SIZE, camera=camera, debug="normals")
    ours = normals_view[..., :3].astype(np.float64) / 255.0 * 2.0 - 1.0
    ours /= np.maximum(np.linalg.norm(ours, axis=-1, keepdims=True), 1e-9)
    truth = visible_normals(smooth, camera, IMAGE_SIZE)
    smooth_depth = visible_depths(smooth, camera, IMAGE_SIZE, frame)
    # Walls and floor, where the smooth outline and the map's texels show the same point: between
    # the two lies the bake's rounding of the outline to texels, which no march can undo.
    same_point = np.abs(smooth_depth - truth_depth) <= DEPTH_TOLERANCE
    below_top = both & same_point & (smooth_depth > DEPTH_TOLERANCE) & np.isfinite(truth[..., 0])
    below_top &= ~_creases(truth)
    angles = np.degrees(np.arccos(np.clip(np.sum(ours[below_top] * truth[below_top], axis=-1), -1.0, 1.0)))
    share = np.mean(angles <= NORMAL_TOLERANCE_DEG)
    assert share >= NORMAL_SHARE, f"normals within {NORMAL_TOLERANCE_DEG} degrees on {share:.4f} of walls and floor"
    assert angles.mean() <= MEAN_NORMAL_DEG, f"normals off by {angles.mean():.2f} degrees on average"


def test_without_a_floor_the_surface_has_holes(gl, tmp_path):
    """The check has teeth: the same asset without a floor leaves the surface around the shapes
    empty, so its coverage is not the quad's."""
    camera = _camera(30.0, 40.0)
    polygons = builtin.shape_sheet()
    mask = builtin.rasterize(polygons, MAP_SIZE // 4, MAP_SIZE // 4)
    place = np.eye(4)
    place[:3, :3], place[:3, 3] = ROTATION, TRANSLATION
    quad = builtin.quad(QUAD_WIDTH, QUAD_HEIGHT).transformed(place)
    bare = tmp_path / "bare.glb"
    extrutool.save_asset(extrutool.apply(quad, extrutool.bake(mask), depth=DEPTH), bare)
    drawn = extrutool.preview(bare, size=IMAGE_SIZE, camera=camera)[..., 3] > 0
    inside = coverage(quad.positions[quad.indices].reshape(-1, 3), camera, IMAGE_SIZE)
    assert np.count_nonzero(inside & ~drawn) > 0.3 * inside.sum()


def _bars(width: int, height: int) -> np.ndarray:
    mask = np.zeros((height, width), bool)
    mask[height // 5 : 4 * height // 5, width // 6 : width // 3] = True
    mask[height // 3 : height // 2, width // 2 : 5 * width // 6] = True
    return mask


def _floor_case(name: str, folder):
    """(asset path, camera, footprint triangles) of one configuration a floor must work with."""
    quad = builtin.quad(QUAD_WIDTH, QUAD_HEIGHT)
    mask = _bars(96, 96)
    options: dict = {"depth": DEPTH, "floor": True}
    meshes = [quad]
    emap = extrutool.bake(mask)
    if name == "tiled":
        options["tiles"] = (3.0, 2.0)
    elif name == "periodic":
        emap, options["tiles"] = extrutool.bake(mask, tileable=True), (2.0, 2.0)
    elif name == "non-square":
        emap = extrutool.bake(_bars(128, 48))
    elif name == "outward":
        options["outward"] = 3.0
    elif name == "double-sided":
        options["double_sided"] = True
    elif name == "atlas-tile":  # the quad's material, named by a first apply, takes a tile
        named = folder / "named.glb"
        extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH), named)
        meshes = [quad]
        emap = extrutool.pack_atlas({"bars": emap, "other": extrutool.bake(_bars(64, 64)[::-1])})
        options["materials"] = {"extrusion": "bars"}
    elif name == "depth-write":  # a panel crossing the volume: the hit's depth decides what shows
        panel = builtin.quad(0.6, 0.3)
        place = np.eye(4)
        place[:3, :3] = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # upright, across the quad
        place[:3, 3] = (0.2, 0.0, 0.0)
        meshes = [quad, panel.transformed(place)]
    path = folder / f"{name}.glb"
    asset = extrutool.apply(named if name == "atlas-tile" else meshes, emap, **options)
    extrutool.save_asset(asset, path)
    theta = 180.0 - 40.0 if name == "double-sided" else 40.0
    t, p = math.radians(theta), math.radians(35.0)
    eye = 3.0 * np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
    camera = Camera(tuple(eye), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), fov_deg=42.0, near=0.5, far=10.0)
    footprint = np.concatenate([mesh.positions[mesh.indices].reshape(-1, 3) for mesh in meshes])
    return path, camera, footprint


FLOOR_CASES = ["tiled", "periodic", "non-square", "outward", "double-sided", "atlas-tile", "depth-write"]


@pytest.mark.parametrize("name", FLOOR_CASES)
def test_a_floor_leaves_no_holes_in_any_configuration(gl, tmp_path, name):
    """Tiling, periodic and non-square maps, outward extrusion, double-sided materials seen from
    behind, atlas tiles and depth writes: with a floor every pixel of the surface is drawn, and
    the floor shows where no shape stands."""
    path, camera, footprint = _floor_case(name, tmp_path)
    stats = extrutool.preview_stats(path, size=(200, 200), camera=camera)
    drawn = stats.image[..., 3] > 0
    inside = coverage(footprint, camera, (200, 200))
    assert inside.sum() > 4000
    assert np.array_equal(drawn, inside), f"{np.count_nonzero(inside & ~drawn)} holes"
    floor = drawn & (stats.hit_depth > 0.999)
    assert floor.sum() > 0.2 * drawn.sum(), "the floor must show around the shapes"
    lit = stats.image[..., :3][drawn].astype(int)
    assert lit.max() > 40, "the floor must be shaded, not black"
