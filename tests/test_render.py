"""Renderer hard cases, each against real extruded geometry: vertical and grazing views,
mirrored UVs, a 4:1 non-square map, tiling, degenerate UVs; plus feature keys and determinism.

The geometry here is the shape the map holds exactly (the union of its shape texels), so the
bound isolates the march: IoU >= 0.998, where the smooth-outline comparison of
test_ground_truth.py also carries the bake's sub-texel discretisation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera
from extrutool.demo import builtin
from extrutool.gltf.extras import DEFAULT_BASE_COLOR, DEFAULT_ROUGHNESS
from extrutool.gltf.materials import SurfaceMaterial
from extrutool.gltf.mesh import SurfaceMesh, surface_mesh
from extrutool.gltf.scene import Primitive

from .groundtruth import (
    coverage,
    extruded_solid,
    iou,
    mesh_triangles,
    texel_polygons,
    tiled,
    uv_frame,
    visible_normals,
)

DEPTH = 0.08
SIZE = (320, 320)
BASE = 0.8  # default base colour; every lit pixel lies between AMBIENT * BASE and BASE
AMBIENT = 0.25


def _quad_with_uvs(uvs: list[tuple[float, float]], width: float = 1.0, height: float = 1.0) -> SurfaceMesh:
    quad = builtin.quad(width, height)
    return surface_mesh(quad.positions, quad.indices, np.array(uvs, float), quad.normals, "quad")


def _camera(theta_deg: float, phi_deg: float = 30.0, distance: float = 2.4) -> Camera:
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    eye = (distance * math.sin(t) * math.cos(p), distance * math.sin(t) * math.sin(p), distance * math.cos(t))
    return Camera(eye, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), fov_deg=40.0, near=0.1, far=10.0)


#: Against the texel-exact solid: measured 0.9993-1.0 over every view and case that uses it
#: (0.99925 at the mirror seam, 0.99944 looking straight down). A 40-step budget for the march
#: (not 64) scores 0.9972 on the 4:1 map and 0.9979 at 89 degrees, which 0.995 passed.
IOU_TARGET = 0.998
#: Relief mapping and POM at 64 steps read the same solid as a height field: measured 0.9979-0.9989.
HEIGHT_FIELD_IOU_TARGET = 0.996


def _render_and_truth(tmp_path, mesh, emap, camera, tiles=(1, 1), depth=DEPTH):
    polygons = texel_polygons(emap.shape)
    path = tmp_path / "asset.glb"
    extrutool.save_asset(extrutool.apply(mesh, emap, depth=depth, tiles=tiles), path)
    rendered = extrutool.preview(path, size=SIZE, camera=camera)
    face = mesh.indices[0]
    frame = uv_frame(mesh.positions[face], mesh.uvs[face], depth)
    footprint = coverage(mesh.positions[mesh.indices].reshape(-1, 3), camera, SIZE)
    truth = coverage(mesh_triangles(extruded_solid(tiled(polygons, tiles), frame)), camera, SIZE) & footprint
    return rendered, truth, footprint


def _assert_sane(rendered: np.ndarray, footprint: np.ndarray) -> None:
    hit = rendered[..., 3] > 0
    assert set(np.unique(rendered[..., 3])) <= {0, 255}
    assert not (hit & ~footprint).any(), "drawn outside the surface"
    lit = rendered[hit][:, :3].astype(int)
    low, high = math.floor(AMBIENT * BASE * 255) - 1, math.ceil(BASE * 255) + 1
    assert ((lit >= low) & (lit <= high)).all(), "a pixel is shaded outside the light's range (NaN normal?)"


@pytest.fixture(scope="module")
def sheet():
    return extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 512, 512))


UPRIGHT = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]


@pytest.mark.parametrize("theta", [0.0, 0.01, 45.0, 80.0, 89.0])
def test_views_from_perpendicular_to_steep(gl, tmp_path, sheet, theta):
    emap = sheet
    rendered, truth, footprint = _render_and_truth(tmp_path, _quad_with_uvs(UPRIGHT), emap, _camera(theta))
    _assert_sane(rendered, footprint)
    assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET


@pytest.mark.parametrize("theta", [89.0, 89.9, 89.99])
def test_grazing_views_over_a_wide_tiled_floor(gl, tmp_path, theta):
    """The camera 3 m from where its centre ray meets a 60 m floor at ``theta`` off the normal
    (0.5 mm above the floor at 89.99): every fragment grazes, the march must stay exact."""
    mask = np.zeros((32, 32), bool)
    mask[4:20, 6:22] = True
    mask[24:27, :] = True  # a bar across the whole copy: walls meet at the copies' edges
    emap = extrutool.bake(mask)
    quad = _quad_with_uvs(UPRIGHT, 60.0, 60.0)
    t = math.radians(theta)
    camera = Camera(
        (0.3, -29.0, 3.0 * math.cos(t)), (0.3, -29.0 + 3.0 * math.sin(t), 0.0), (0.0, 0.0, 1.0), 40.0, 0.001, 200.0
    )
    rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, camera, tiles=(30, 30), depth=0.05)
    _assert_sane(rendered, footprint)
    assert truth.sum() > 5000
    assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET


def test_exactly_vertical_ray_with_up_along_the_view(gl, tmp_path, sheet):
    emap = sheet
    camera = Camera((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), fov_deg=40.0, near=0.1, far=10.0)
    rendered, truth, footprint = _render_and_truth(tmp_path, _quad_with_uvs(UPRIGHT), emap, camera)
    _assert_sane(rendered, footprint)
    assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET


@pytest.mark.parametrize(
    "uvs",
    [[(1.0, 0.0), (0.0, 0.0), (0.0, 1.0), (1.0, 1.0)], [(0.0, 1.0), (1.0, 1.0), (1.0, 0.0), (0.0, 0.0)]],
    ids=["mirrored-u", "mirrored-v"],
)
def test_mirrored_uvs_give_the_mirror_image(gl, tmp_path, sheet, uvs):
    emap = sheet
    mesh = _quad_with_uvs(uvs)
    for theta in (45.0, 70.0):
        rendered, truth, footprint = _render_and_truth(tmp_path, mesh, emap, _camera(theta, 200.0))
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET
    # ... and not the unmirrored extrusion: the check can tell the two apart.
    unmirrored = _render_and_truth(tmp_path, _quad_with_uvs(UPRIGHT), emap, _camera(70.0, 200.0))[1]
    assert iou(rendered[..., 3] > 0, unmirrored) < 0.9


def _mirror_seam_strip(right_width: float) -> SurfaceMesh:
    """Two quads side by side sharing the seam's two vertices, the right one's UVs mirrored (u
    runs back from 1 to 0), as a symmetric model's halves share their seam."""
    positions = np.array(
        [(-1, 0.5, 0), (0, 0.5, 0), (0, -0.5, 0), (-1, -0.5, 0), (right_width, 0.5, 0), (right_width, -0.5, 0)], float
    )
    uvs = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0, 0), (0, 1)], float)
    indices = np.array([(0, 3, 2), (0, 2, 1), (1, 2, 5), (1, 5, 4)])
    return surface_mesh(positions, indices, uvs, np.tile((0.0, 0.0, 1.0), (6, 1)), "seam")


def test_only_mirror_seams_split_vertices():
    from extrutool.core.frames import split_at_mirror_seams

    for mesh in (builtin.quad(), builtin.box(), _quad_with_uvs([(1.0, 0.0), (0.0, 0.0), (0.0, 1.0), (1.0, 1.0)])):
        source, faces = split_at_mirror_seams(mesh.uvs, mesh.indices)
        assert np.array_equal(source, np.arange(len(mesh.uvs))) and np.array_equal(faces, mesh.indices)
    seam = _mirror_seam_strip(0.6)
    source, faces = split_at_mirror_seams(seam.uvs, seam.indices)
    assert list(source) == [0, 1, 2, 3, 4, 5, 1, 2]  # the seam's two vertices, once more
    assert not set(faces[:2].ravel()) & set(faces[2:].ravel())  # the halves share no vertex now
    assert np.array_equal(seam.uvs[source][faces], seam.uvs[seam.indices])  # every corner where it was


@pytest.mark.parametrize("right_width", [1.0, 0.6])
def test_a_mirror_seam_with_shared_vertices(gl, tmp_path, sheet, monkeypatch, right_width):
    """Each half against its own real solid: the seam's shared vertices are split per side (a
    symmetric seam's averaged dP/du is zero; an asymmetric one's is far too short), and the
    same check fails when they are not."""
    from extrutool.render import renderer

    mesh = _mirror_seam_strip(right_width)
    path = tmp_path / "seam.glb"
    extrutool.save_asset(extrutool.apply(mesh, sheet, depth=DEPTH), path)
    polygons = texel_polygons(sheet.shape)
    camera = _camera(50.0, 250.0, distance=3.0)
    truth = np.zeros(SIZE[::-1], bool)
    for half in (mesh.indices[:2], mesh.indices[2:]):
        frame = uv_frame(mesh.positions[half[0]], mesh.uvs[half[0]], DEPTH)
        solid = coverage(mesh_triangles(extruded_solid(polygons, frame)), camera, SIZE)
        truth |= solid & coverage(mesh.positions[half].reshape(-1, 3), camera, SIZE)
    rendered = extrutool.preview(path, size=SIZE, camera=camera)
    _assert_sane(rendered, coverage(mesh.positions[mesh.indices].reshape(-1, 3), camera, SIZE))
    assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET
    monkeypatch.setattr(renderer, "split_at_mirror_seams", lambda uvs, indices: (np.arange(len(uvs)), indices))
    shared = extrutool.preview(path, size=SIZE, camera=camera)
    assert iou(shared[..., 3] > 0, truth) < 0.95  # the check can tell


def test_non_square_map_four_to_one(gl, tmp_path, sheet):
    """A 1024 x 256 map on a 2 m x 1 m quad: texels 2 mm by 4 mm, the elliptical case."""
    emap = extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 1024, 256))
    quad = _quad_with_uvs(UPRIGHT, 2.0, 1.0)
    for theta, phi in ((0.0, 0.0), (45.0, 10.0), (45.0, 100.0), (70.0, 60.0)):
        camera = _camera(theta, phi, distance=3.5)
        rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, camera)
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, (theta, phi)


def test_tiled_map_repeats_without_crossing_copies(gl, tmp_path, sheet):
    emap = extrutool.bake(builtin.rasterize(builtin.shape_sheet(), 256, 256))
    quad = _quad_with_uvs(UPRIGHT, 2.0, 1.0)
    for theta, phi in ((30.0, 20.0), (65.0, 160.0)):
        camera = _camera(theta, phi, distance=3.5)
        rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, camera, tiles=(3, 2))
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, (theta, phi)


def _look(eye, target=(0.0, 0.0, 0.0)) -> Camera:
    return Camera(eye, target, (0.0, 1.0, 0.0), fov_deg=40.0, near=0.1, far=10.0)


def test_tiled_march_crosses_empty_copies_into_the_next_wall(gl, tmp_path):
    """A wall at the start of each copy, seen through the empty rest of the previous copy."""
    mask = np.zeros((128, 128), bool)
    mask[:, :8] = True
    emap = extrutool.bake(mask)
    quad = _quad_with_uvs(UPRIGHT, 2.0, 1.0)
    for eye in ((-1.7, 0.0, 1.7), (-2.5, 0.0, 1.0), (1.9, 0.4, 1.4)):
        rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, _look(eye), tiles=(4, 1), depth=0.15)
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, eye


def test_shape_touching_the_border_does_not_wrap_round(gl, tmp_path):
    """Rays leaving through one edge must not meet the shape on the opposite edge."""
    mask = np.zeros((128, 128), bool)
    mask[:64, 120:] = True
    mask[64:, :8] = True
    emap = extrutool.bake(mask)
    quad = _quad_with_uvs(UPRIGHT)
    for eye in ((1.6, 0.3, 1.2), (-1.6, -0.3, 1.2), (0.2, 1.6, 1.2), (0.1, -1.7, 1.0)):
        rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, _look(eye), depth=0.15)
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, eye


def test_degenerate_uvs_render_the_plain_surface(gl, tmp_path, sheet):
    emap = sheet
    mesh = _quad_with_uvs([(0.5, 0.5)] * 4)
    path = tmp_path / "flat.glb"
    extrutool.save_asset(extrutool.apply(mesh, emap, depth=DEPTH), path)
    camera = _camera(40.0)
    rendered = extrutool.preview(path, size=SIZE, camera=camera)
    footprint = coverage(mesh.positions[mesh.indices].reshape(-1, 3), camera, SIZE)
    _assert_sane(rendered, footprint)
    assert ((rendered[..., 3] > 0) == footprint).all()


def test_renders_are_deterministic(gl, tmp_path, sheet):
    emap = sheet
    path = tmp_path / "asset.glb"
    extrutool.save_asset(extrutool.apply(_quad_with_uvs(UPRIGHT), emap, depth=DEPTH), path)
    first = extrutool.preview(path, size=SIZE, camera=_camera(50.0))
    assert first.tobytes() == extrutool.preview(path, size=SIZE, camera=_camera(50.0)).tobytes()


@pytest.mark.parametrize("method", ["exact", "4sed", "subpixel"])
def test_every_distance_method_renders_its_shape_exactly(gl, tmp_path, method):
    from extrutool.bench import scenes

    coverage = scenes.disks_scene(256).coverage
    emap = extrutool.bake(coverage, method=method)
    assert emap.distance_method == method
    quad = _quad_with_uvs(UPRIGHT)
    for theta, phi in ((0.0, 0.0), (50.0, 40.0), (75.0, 230.0)):
        rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, _camera(theta, phi, 1.8))
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, (theta, phi)


def test_tileable_map_tiles_without_a_seam(gl, tmp_path):
    """Shapes cut by the map's edges continue in the next copy; periodic distances let the
    march step across copies freely (no per-copy clamp is compiled in)."""
    mask = np.zeros((64, 64), bool)
    mask[20:44, 56:] = True
    mask[20:44, :8] = True  # one block split by the wrap
    mask[:6, 10:30] = True
    mask[58:, 10:30] = True  # and one split top to bottom
    emap = extrutool.bake(mask, tileable=True)
    quad = _quad_with_uvs(UPRIGHT, 2.0, 1.0)
    from extrutool.gltf.scene import Primitive
    from extrutool.render.renderer import features_for

    material = extrutool.apply(quad, emap, depth=0.1, tiles=(4, 2)).material
    assert not features_for(Primitive(quad, SurfaceMaterial(), material, emap.to_rgba(8))).tiled
    for eye in ((-1.8, 0.2, 1.6), (1.2, -1.5, 1.2)):
        rendered, truth, footprint = _render_and_truth(tmp_path, quad, emap, _look(eye), tiles=(4, 2), depth=0.1)
        _assert_sane(rendered, footprint)
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, eye


def test_debug_views_and_stats(gl, tmp_path, sheet):
    emap = sheet
    path = tmp_path / "asset.glb"
    extrutool.save_asset(extrutool.apply(_quad_with_uvs(UPRIGHT), emap, depth=DEPTH), path)
    vertical, oblique = _camera(0.0), _camera(55.0, 20.0)
    for camera in (vertical, oblique):
        normals = extrutool.preview(path, size=SIZE, camera=camera, debug="normals").astype(int)
        depth = extrutool.preview(path, size=SIZE, camera=camera, debug="depth")
        hit = normals[..., 3] > 0
        tops, walls = hit & (depth[..., 0] == 0), hit & (depth[..., 0] > 0)
        assert tops.any() and walls.any()
        # Top faces take the polygon's normal, (0, 0, 1); a few "tops" are walls hit within 1/255 of it.
        assert (np.abs(normals[tops][:, :3] - [128, 128, 255]) <= 1).all(axis=1).mean() > 0.97
        assert (np.abs(normals[walls][:, 2] - 128) <= 2).all()  # walls stand upright: normal.z = 0
    hit = extrutool.preview(path, size=SIZE, camera=vertical)[..., 3] > 0
    uv = extrutool.preview(path, size=SIZE, camera=vertical, debug="uv")
    columns = np.nonzero(hit.any(axis=0))[0]
    left, right = uv[hit[:, columns[0]], columns[0], 0].mean(), uv[hit[:, columns[-1]], columns[-1], 0].mean()
    assert right > left + 150  # u runs left to right across the quad

    # The iterations view also draws what misses cost: half transparent, hits opaque.
    heat = extrutool.preview(path, size=SIZE, camera=oblique, debug="iterations")
    shown = extrutool.preview(path, size=SIZE, camera=oblique)[..., 3] > 0
    footprint = coverage(builtin.quad().positions[builtin.quad().indices].reshape(-1, 3), oblique, SIZE)
    assert ((heat[..., 3] == 255) == shown).all() and ((heat[..., 3] == 128) == (footprint & ~shown)).all()
    stats = extrutool.preview_stats(path, size=SIZE, camera=oblique)
    assert stats.covered_pixels == int((stats.image[..., 3] > 0).sum()) > 0
    assert (
        1.0
        <= stats.mean_iterations
        <= stats.max_iterations
        <= extrutool.ExtrusionMaterial.__dataclass_fields__["max_steps"].default
    )
    reported = stats.frame_ms  # reported, never bounded: speed belongs in benchmarks
    assert isinstance(reported, float)
    from_above = extrutool.preview_stats(path, size=SIZE, camera=vertical)
    assert from_above.mean_iterations < 1.5  # a vertical ray settles on its first sample


def _panel_scene(tmp_path, emap, quad):
    """The quad extruded (red) and a plain panel (green) halfway down the extrusion's depth, in
    one scene (so the hit's depth is written); with the truth of which shows where, from the
    real extruded solid and the same panel, and a function giving what the preview shows (1
    where the extrusion does, 2 where the panel does, 0 where neither)."""
    from extrutool.gltf.scene import Scene, load_scene

    from .groundtruth import visible_ids

    asset = tmp_path / "quad.glb"
    extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH, base_color=(0.9, 0.1, 0.1, 1.0)), asset)
    extruded = load_scene(asset).primitives[0]
    place = np.eye(4)
    place[:3, 3] = (0.15, -0.1, -DEPTH / 2)  # halfway down the extrusion's depth
    panel_mesh = builtin.quad(0.6, 0.6).transformed(place)
    scene = Scene((extruded, Primitive(panel_mesh, SurfaceMaterial(base_color=(0.1, 0.9, 0.1, 1.0)))))
    camera = _camera(55.0, 200.0)

    face = quad.indices[0]
    frame = uv_frame(quad.positions[face], quad.uvs[face], DEPTH)
    solid = mesh_triangles(extruded_solid(texel_polygons(emap.shape), frame))
    truth = visible_ids([solid, panel_mesh.positions[panel_mesh.indices].reshape(-1, 3)], camera, SIZE)

    def shown() -> np.ndarray:
        image = extrutool.preview(scene, size=SIZE, camera=camera)
        ids = np.where(image[..., 0] > image[..., 1], 1, 2)
        return np.where(image[..., 3] > 0, ids, 0)

    return camera, truth, shown


def test_extrusions_meet_other_geometry_where_real_geometry_would(gl, tmp_path, sheet, monkeypatch):
    """A plain panel halfway down the extrusion: with the hit's depth written, walls behind it
    hide and walls in front show, as with the real extruded solid and the same panel."""
    from extrutool.render import renderer

    quad = _quad_with_uvs(UPRIGHT)
    camera, truth, shown = _panel_scene(tmp_path, sheet, quad)
    footprint = coverage(quad.positions[quad.indices].reshape(-1, 3), camera, SIZE)
    # Inside the quad's footprint (where the preview can draw walls), whichever the truth shows.
    region = footprint & (truth > 0)

    with_depth = shown()
    agreement = (with_depth[region] == truth[region]).mean()
    assert agreement >= 0.999, agreement  # measured 1.0
    assert ((truth == 2) & footprint).sum() > 500  # the panel really hides walls somewhere

    flat = renderer.features_for
    monkeypatch.setattr(renderer, "features_for", lambda p, s=None, *, others=False: flat(p, s, others=False))
    without = shown()
    assert (without[region] == truth[region]).mean() < agreement - 0.01  # the check can tell


def test_a_frameless_vertex_leaves_the_rest_of_its_triangle_exact(gl, tmp_path, sheet, monkeypatch):
    """One corner of the quad without a frame (as a vertex touching only degenerate-UV faces
    has): its triangle draws the plain surface where that corner weighs half or more, and
    elsewhere takes its other two vertices' frames alone, here the quad's true one, so the
    extrusion there, walls hidden by the panel included (the depth written), is the real solid's."""
    from extrutool.render import renderer

    quad = _quad_with_uvs(UPRIGHT)
    first, second = (set(map(int, triangle)) for triangle in quad.indices)
    (corner,) = second - first  # in one triangle only: the other is untouched
    others = [int(v) for v in quad.indices[1] if v != corner]
    derivatives = renderer.uv_derivatives

    def without_the_corner(positions, uvs, indices):
        dpdu, dpdv = derivatives(positions, uvs, indices)
        dpdu[corner] = dpdv[corner] = 0.0
        return dpdu, dpdv

    monkeypatch.setattr(renderer, "uv_derivatives", without_the_corner)
    camera, truth, shown = _panel_scene(tmp_path, sheet, quad)
    p = quad.positions
    a, b, c = p[others[0]], p[others[1]], p[corner]

    def weighing_less_than(weight: float) -> np.ndarray:  # pixels where the corner's weight is below it
        near_a, near_b = a + weight * (c - a), b + weight * (c - b)
        return coverage(np.array([a, near_a, near_b, a, near_b, b]), camera, SIZE)

    blended = weighing_less_than(0.4) & (truth > 0)
    plain = coverage(np.array([p[v] for v in quad.indices[1]]), camera, SIZE) & ~weighing_less_than(0.6)
    drawn = shown()
    assert blended.sum() > 2000 and ((truth == 2) & blended).sum() > 200  # the panel hides walls there
    agreement = (drawn[blended] == truth[blended]).mean()
    assert agreement >= 0.999, agreement  # measured 1.0
    assert (drawn[plain] == 1).all()  # the plain surface, opaque, where the corner weighs most


def test_several_views_in_one_call(gl, tmp_path, sheet):
    emap = sheet
    path = tmp_path / "crate.glb"
    extrutool.save_asset(extrutool.apply(builtin.box(), emap, depth=DEPTH), path)
    views = extrutool.preview_views(path, orbit=4, size=(96, 80))
    assert list(views) == ["orbit-000", "orbit-001", "orbit-002", "orbit-003"]
    images = list(views.values())
    assert all(image.shape == (80, 96, 4) and (image[..., 3] > 0).mean() > 0.1 for image in images)
    assert len({image.tobytes() for image in images}) == 4  # four different sides
    # Each view is exactly what a single preview with that camera gives.
    cameras = extrutool.orbit(extrutool.load_scene(path).surface_bounds, 4, 96 / 80)  # what previews frame
    single = extrutool.preview(path, size=(96, 80), camera=cameras["orbit-002"])
    assert single.tobytes() == views["orbit-002"].tobytes()
    sheet_image = extrutool.contact_sheet(views)
    assert sheet_image.shape == (160, 192, 4)
    assert sheet_image[80:, 96:].tobytes() == views["orbit-003"].tobytes()


def _stats_and_truth(tmp_path, mesh, emap, camera, *, tiles=(1, 1), depth=DEPTH, max_steps=None):
    """Render with stats, and the texel-exact truth, for the stability cases below."""
    path = tmp_path / "case.glb"
    options = {} if max_steps is None else {"max_steps": max_steps}
    extrutool.save_asset(extrutool.apply(mesh, emap, depth=depth, tiles=tiles, **options), path)
    stats = extrutool.preview_stats(path, size=SIZE, camera=camera)
    face = mesh.indices[0]
    frame = uv_frame(mesh.positions[face], mesh.uvs[face], depth)
    footprint = coverage(mesh.positions[mesh.indices].reshape(-1, 3), camera, SIZE)
    truth = coverage(mesh_triangles(extruded_solid(tiled(texel_polygons(emap.shape), tiles), frame)), camera, SIZE)
    return stats, truth & footprint, footprint


@pytest.mark.parametrize("tiles", [1, 2, 7, 16, 64])
def test_maps_tiled_1_to_64_times(gl, tmp_path, tiles):
    mask = np.zeros((32, 32), bool)
    mask[6:22, 8:26] = True
    mask[26:28, :] = True
    emap = extrutool.bake(mask)
    stats, truth, footprint = _stats_and_truth(
        tmp_path, _quad_with_uvs(UPRIGHT, 2.0, 1.0), emap, _camera(50.0, 30.0, 3.0), tiles=(tiles, tiles)
    )
    _assert_sane(stats.image, footprint)
    assert stats.max_iterations <= 64
    assert iou(stats.image[..., 3] > 0, truth) >= IOU_TARGET


@pytest.mark.parametrize("case", ["full", "one-texel", "one-texel-line"])
def test_degenerate_shapes(gl, tmp_path, case):
    mask = np.zeros((64, 64), bool)
    if case == "full":
        mask[:] = True
    elif case == "one-texel":
        mask[30, 33] = True
    else:
        mask[31, 4:60] = True
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("ignore")
        emap = extrutool.bake(mask)
    stats, truth, footprint = _stats_and_truth(tmp_path, _quad_with_uvs(UPRIGHT), emap, _camera(40.0, 70.0, 1.2))
    _assert_sane(stats.image, footprint)
    assert stats.max_iterations <= 64
    hit = stats.image[..., 3] > 0
    # Measured 1.0, 1.0 and 0.99985. The single texel covers 152 pixels: 0.98 allows three astray.
    assert iou(hit, truth) >= (0.98 if case == "one-texel" else IOU_TARGET)
    assert hit.any()


def test_empty_map_shows_nothing(gl, tmp_path):
    """A map with no shape (built directly: bake refuses one) renders no pixel and no NaN."""
    from extrutool.baking.extrusion_map import ExtrusionMap

    empty = ExtrusionMap(
        np.zeros((16, 16), bool), np.full((16, 16), 64.0, np.float32), np.tile(np.float32([1, 0]), (16, 16, 1)), 64.0
    )
    path = tmp_path / "empty.glb"
    extrutool.save_asset(extrutool.apply(_quad_with_uvs(UPRIGHT), empty, depth=DEPTH), path)
    stats = extrutool.preview_stats(path, size=SIZE, camera=_camera(45.0))
    assert stats.covered_pixels == 0


@pytest.mark.parametrize("depth", [1e-6, 1e-3, 1.0, 1e3])
def test_depths_from_a_micron_to_a_kilometre(gl, tmp_path, sheet, depth):
    emap = sheet
    camera = (
        _camera(45.0, 30.0)
        if depth < 10
        else Camera((1.2, 0.8, 1.5), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0, 0.1, 5000.0)
    )
    stats, truth, footprint = _stats_and_truth(tmp_path, _quad_with_uvs(UPRIGHT), emap, camera, depth=depth)
    _assert_sane(stats.image, footprint)
    assert stats.max_iterations <= 64
    assert iou(stats.image[..., 3] > 0, truth) >= IOU_TARGET


def test_degenerate_uv_triangle_among_good_ones(gl, tmp_path, sheet):
    """One triangle of a strip has zero-area UVs: it draws as the plain surface, its neighbours
    still extrude, nothing is NaN."""
    emap = sheet
    positions = np.array([(-1, 0.5, 0), (0, 0.5, 0), (0, -0.5, 0), (-1, -0.5, 0), (1, 0.5, 0), (1, -0.5, 0)], float)
    uvs = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5), (0.5, 0.5)], float)
    indices = np.array([(0, 3, 2), (0, 2, 1), (1, 2, 5), (1, 5, 4)])
    mesh = surface_mesh(positions, indices, uvs, np.tile((0.0, 0.0, 1.0), (6, 1)), "strip")
    path = tmp_path / "strip.glb"
    extrutool.save_asset(extrutool.apply(mesh, emap, depth=DEPTH), path)
    camera = _camera(35.0, 60.0, 3.0)
    image = extrutool.preview(path, size=SIZE, camera=camera)
    _assert_sane(image, coverage(positions[indices].reshape(-1, 3), camera, SIZE))
    good = coverage(positions[indices[:2]].reshape(-1, 3), camera, SIZE)
    hit = image[..., 3] > 0
    assert 0.1 < hit[good].mean() < 0.9  # the good quad extrudes: some of it is see-through


def test_quad_far_from_the_origin(gl, tmp_path, sheet):
    """1e4 scene units away: float32 positions keep about a millimetre; the march, which works
    relative to the fragment, must stay as exact as at the origin."""
    emap = sheet
    offset = np.array([1e4, -1e4, 1e4])
    place = np.eye(4)
    place[:3, 3] = offset
    mesh = _quad_with_uvs(UPRIGHT).transformed(place)
    near = _camera(50.0, 30.0)
    camera = Camera(tuple(np.add(near.eye, offset)), tuple(offset), near.up, near.fov_deg, 0.1, 10.0)
    stats, truth, footprint = _stats_and_truth(tmp_path, mesh, emap, camera)
    _assert_sane(stats.image, footprint)
    assert iou(stats.image[..., 3] > 0, truth) >= 0.993  # measured 0.9942: float32 positions


def _grown_shape(mask: np.ndarray, reach: float) -> list[list[np.ndarray]]:
    """The texel-exact shape grown by ``reach`` texels, measured like the map's distances (from
    shape texel centres): the union of disks of that radius round every outline texel's centre
    and the shape itself, in UV."""
    import shapely

    height, width = mask.shape
    padded = np.pad(mask, 1)
    outline = mask & ~(padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:])
    rows, cols = np.nonzero(outline)
    scale = np.array([1.0 / width, 1.0 / height])
    disks = [shapely.Point(0.0, 0.0).buffer(reach, quad_segs=16)]
    pieces = [
        shapely.affinity.scale(
            shapely.affinity.translate(disks[0], c + 0.5, r + 0.5), scale[0], scale[1], origin=(0, 0)
        )
        for r, c in zip(rows, cols, strict=True)
    ]
    shape = shapely.union_all(
        [shapely.MultiPolygon([shapely.Polygon(ring[0], ring[1:]) for ring in texel_polygons(mask)])]
    )
    # Drop the near-collinear vertices the disks leave along straight edges (a fiftieth of a
    # texel): earcut's triangulation of the cap loses slivers along such runs.
    grown = shapely.union_all([*pieces, shape]).simplify(0.02 / max(width, height))
    parts = list(getattr(grown, "geoms", [grown]))
    return [[np.asarray(p.exterior.coords)[:-1], *(np.asarray(h.coords)[:-1] for h in p.interiors)] for p in parts]


@pytest.mark.parametrize("reach", [3.0, 8.0])
def test_outward_extrusion_matches_the_grown_shape(gl, tmp_path, reach):
    """Paper 4.3: the wall is the level set at ``outward`` texels from the shape."""
    mask = np.zeros((128, 128), bool)
    mask[30:60, 20:50] = True  # a square: its corners must come out rounded
    mask[80:84, 20:110] = True  # a bar
    mask[40, 90] = True  # one texel: grows into a disk
    # A short range keeps 8-bit levels fine (16/255 texel): the level set is read from them.
    emap = extrutool.bake(mask, max_distance=16.0)
    quad = _quad_with_uvs(UPRIGHT)
    path = tmp_path / "outward.glb"
    extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH, outward=reach), path)
    face = quad.indices[0]
    frame = uv_frame(quad.positions[face], quad.uvs[face], DEPTH)
    solid = mesh_triangles(extruded_solid(_grown_shape(mask, reach), frame))
    # The shipped map is 8-bit: its floored distances put the level set up to 16/255 texel
    # outside the exact one, worth about half a percent of IoU here (measured 0.992-0.999).
    # From straight above, the image is turned 20 degrees about the view: with the quad's axes
    # on the pixel grid, that offset flips whole rows of pixels along straight walls.
    turned = Camera((0.0, 0.0, 1.8), (0.0, 0.0, 0.0), (math.sin(0.35), math.cos(0.35), 0.0), 40.0, 0.1, 10.0)
    for camera in (turned, _camera(45.0, 30.0, 1.8), _camera(70.0, 200.0, 1.8)):
        image = extrutool.preview(path, size=SIZE, camera=camera)
        footprint = coverage(quad.positions[quad.indices].reshape(-1, 3), camera, SIZE)
        _assert_sane(image, footprint)
        truth = coverage(solid, camera, SIZE) & footprint
        assert iou(image[..., 3] > 0, truth) >= 0.99, (reach, camera.eye, iou(image[..., 3] > 0, truth))
    grown = extrutool.preview(path, size=SIZE, camera=_camera(0.0))[..., 3] > 0
    extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH), path)
    assert grown.sum() > 1.3 * (extrutool.preview(path, size=SIZE, camera=_camera(0.0))[..., 3] > 0).sum()


@pytest.mark.parametrize("outward", [0.0, 4.0])
def test_march_agrees_with_a_dense_cpu_ray_cast(gl, tmp_path, outward):
    """The shader's sphere tracing against brute-force sampling of the same shipped map."""
    from .reference import cast_hits

    mask = np.zeros((96, 96), bool)
    mask[20:50, 14:44] = True
    mask[70:73, 10:86] = True
    mask[30:60, 66:69] = True
    emap = extrutool.bake(mask, max_distance=16.0)
    quad = _quad_with_uvs(UPRIGHT, 2.0, 1.0)
    path = tmp_path / "cast.glb"
    extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH, outward=outward), path)
    for theta, phi in ((30.0, 20.0), (65.0, 250.0)):
        camera = _camera(theta, phi, 3.0)
        rendered = extrutool.preview(path, size=SIZE, camera=camera)[..., 3] > 0
        reference = cast_hits(emap.to_rgba(8), 16.0, (2.0, 1.0), DEPTH, camera, SIZE, outward=outward)[0]
        assert reference.sum() > 1000
        # Outward walls lie on a bilinearly filtered level set, and the rasteriser's filtering
        # arithmetic (fixed point on llvmpipe) is not the reference's float64: 0.997 measured.
        target = 0.998 if outward == 0 else 0.995
        assert iou(rendered, reference) >= target, (outward, theta, iou(rendered, reference))


@pytest.mark.parametrize("scene_name", ["text", "shapes"])
def test_mean_iterations_on_the_papers_scenes_with_30_steps(gl, tmp_path, scene_name):
    """Issue target: at most 8 march iterations per covered pixel with the paper's 30-step
    budget, on its text and shapes maps (512^2) with a plane filling most of the screen."""
    from extrutool.bench import scenes

    mask = scenes.text_mask(512) if scene_name == "text" else scenes.shapes_mask(512)
    path = tmp_path / f"{scene_name}.glb"
    extrutool.save_asset(extrutool.apply(builtin.quad(2.0, 2.0), extrutool.bake(mask), depth=0.1, max_steps=30), path)
    for theta in (0.0, 30.0, 60.0, 80.0):
        t = math.radians(theta)
        camera = Camera((0.0, -2.2 * math.sin(t), 2.2 * math.cos(t)), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 45.0)
        stats = extrutool.preview_stats(path, size=(512, 384), camera=camera)
        assert stats.covered_pixels > 10000
        assert stats.mean_iterations <= 8.0, (theta, stats.mean_iterations)
        assert stats.max_iterations <= 30


def test_several_lights_add_up(gl, tmp_path, sheet):
    """The key lights share one irradiance (docs/rendering.md): in linear light, two lights give
    the mean of each alone (the ambient is the same in all three frames)."""
    from .brdf_reference import srgb_decode, srgb_encode

    emap = sheet
    path = tmp_path / "lights.glb"
    extrutool.save_asset(extrutool.apply(_quad_with_uvs(UPRIGHT), emap, depth=DEPTH), path)
    camera = _camera(50.0, 110.0)
    left, right = (1.0, 0.0, 0.2), (-1.0, 0.0, 0.2)  # opposite sides
    one = extrutool.preview(path, size=SIZE, camera=camera, light=left).astype(int)
    other = extrutool.preview(path, size=SIZE, camera=camera, light=right).astype(int)
    both = extrutool.preview(path, size=SIZE, camera=camera, light=[left, right]).astype(int)
    hit = both[..., 3] > 0
    mean = 0.5 * (srgb_decode(one[..., :3] / 255.0) + srgb_decode(other[..., :3] / 255.0))
    expected = np.rint(srgb_encode(mean) * 255.0)
    assert np.abs(both[hit][:, :3] - expected[hit]).max() <= 1  # measured 1: the 8-bit rounding of each frame
    assert (np.abs(both[hit][:, 0] - one[hit][:, 0]) > 10).mean() > 0.3  # the second light really counts
    with pytest.raises(extrutool.UsageError, match="light directions"):
        extrutool.preview(path, size=SIZE, camera=camera, light=[left] * 9)


def test_self_shadows_match_a_cpu_shadow_cast(gl, tmp_path):
    """Walls facing the light are unlit exactly where a ray to the light meets the shape."""
    from .reference import cast_shadows

    mask = np.zeros((96, 96), bool)
    for left in range(10, 90, 12):
        mask[20:76, left : left + 4] = True  # bars side by side: each shades its neighbour
    emap = extrutool.bake(mask)
    quad = _quad_with_uvs(UPRIGHT)
    path = tmp_path / "shadows.glb"
    depth = 0.15
    extrutool.save_asset(extrutool.apply(quad, emap, depth=depth), path)
    camera = _camera(45.0, 110.0, 1.8)
    light = (-0.8, 0.1, 0.5)  # low from the left: bars shade the walls on their right
    shaded = extrutool.preview(path, size=SIZE, camera=camera, light=light, shadows=True).astype(int)
    normals = extrutool.preview(path, size=SIZE, camera=camera, debug="normals").astype(float)
    hit_depth = extrutool.preview(path, size=SIZE, camera=camera, debug="depth")[..., 0]
    wall, shadowed = cast_shadows(emap.to_rgba(8), (1.0, 1.0), depth, camera, SIZE, light)
    normal = normals[..., :3] / 255.0 * 2.0 - 1.0
    facing = (normal @ (np.asarray(light) / np.linalg.norm(light))) > 0.3
    # Walls by both accounts: where the reference's first sample below the top lands a hair's
    # breadth inside a shape the preview shows the top face, which is never shadowed.
    judged = wall & (hit_depth > 0) & facing & (shaded[..., 3] > 0)
    assert judged.sum() > 1000
    # A shadowed wall has lost the key light's share: darker than without shadows (by 20 levels
    # or more at these angles); a lit one is unchanged.
    unshadowed = extrutool.preview(path, size=SIZE, camera=camera, light=light).astype(int)
    dark = unshadowed[..., 0] - shaded[..., 0] > 2
    agreement = (dark[judged] == shadowed[judged]).mean()
    # Measured 0.9996 (0.996 before); the light's direction tilted 2 degrees scores 0.976.
    assert shadowed[judged].mean() > 0.2 and agreement >= 0.997, (shadowed[judged].mean(), agreement)
    # The same light twice (the unrolled loop's second pass marches its own shadow ray): the same
    # walls are dark, and no others.
    twice = extrutool.preview(path, size=SIZE, camera=camera, light=[light, light], shadows=True).astype(int)
    assert (((unshadowed[..., 0] - twice[..., 0] > 2) == dark)[judged]).all()


def _flat_shading(camera: Camera, normal, light) -> np.ndarray:
    """The reference BRDF's red channel (8-bit sRGB) of a flat surface with ``normal`` in the
    default extrusion material, seen at every pixel of the view (its view direction)."""
    from .brdf_reference import lit_color, pixel_rays, srgb_encode

    _, directions = pixel_rays(camera, SIZE)
    view = -directions.reshape(-1, 3)
    count = len(view)
    base = np.broadcast_to(np.asarray(DEFAULT_BASE_COLOR[:3], np.float64), (count, 3))
    normals = np.broadcast_to(np.asarray(normal, np.float64), (count, 3))
    lights = np.asarray(light, np.float64) / np.linalg.norm(light)
    color = lit_color(base, np.zeros(count), np.full(count, DEFAULT_ROUGHNESS), normals, view, lights[None])
    return np.rint(srgb_encode(np.clip(color, 0.0, 1.0))[:, 0] * 255.0).reshape(SIZE[1], SIZE[0])


def test_double_sided_surfaces_show_their_own_extrusion_from_behind(gl, tmp_path, sheet):
    """From behind, a double-sided quad shows the shape extruded into the surface from that
    side (the real solid reflected through the polygon); a single-sided one shows nothing."""
    quad = _quad_with_uvs(UPRIGHT)
    single, double = tmp_path / "single.glb", tmp_path / "double.glb"
    extrutool.save_asset(extrutool.apply(quad, sheet, depth=DEPTH), single)
    extrutool.save_asset(extrutool.apply(quad, sheet, depth=DEPTH, double_sided=True), double)
    face = quad.indices[0]
    frame = uv_frame(quad.positions[face], quad.uvs[face], DEPTH)
    frame[:3, 2] *= -1.0  # into the surface from the back
    solid = mesh_triangles(extruded_solid(texel_polygons(sheet.shape), frame))
    footprint_triangles = quad.positions[quad.indices].reshape(-1, 3)
    for theta, phi in ((180.0, 0.0), (135.0, 30.0), (115.0, 200.0)):
        camera = _camera(theta, phi)
        footprint = coverage(footprint_triangles, camera, SIZE)
        assert not (extrutool.preview(single, size=SIZE, camera=camera)[..., 3] > 0).any(), "back face drawn"
        rendered = extrutool.preview(double, size=SIZE, camera=camera, light=tuple(camera.eye))
        _assert_sane(rendered, footprint)
        truth = coverage(solid, camera, SIZE) & footprint
        assert iou(rendered[..., 3] > 0, truth) >= IOU_TARGET, theta
        # The top faces face the viewer, lit by a light at the eye: the reference's shading of
        # the back's normal, pixel by pixel (facing away, they would get the ambient alone).
        depth_view = extrutool.preview(double, size=SIZE, camera=camera, debug="depth")
        tops = (rendered[..., 3] > 0) & (depth_view[..., 0] == 0)
        expected = _flat_shading(camera, -quad.normals[0], tuple(camera.eye))
        assert np.median(np.abs(rendered[..., 0][tops].astype(int) - expected[tops])) <= 1, (
            "the back is shaded as if it faced away"
        )
    # From the front, double-sided changes nothing.
    camera = _camera(50.0)
    front = extrutool.preview(double, size=SIZE, camera=camera)
    assert front.tobytes() == extrutool.preview(single, size=SIZE, camera=camera).tobytes()


def test_refinement_puts_outward_hits_on_the_level_set(gl, tmp_path):
    """Outward walls are a level set crossed in quarter-texel steps: bisection puts the hits
    within a sample or two of a dense CPU cast (4 steps, the default); without it (refine 0) they land up to a step
    deep. The texel walk needs none: its first sample inside is within 0.01 texel of the wall."""
    from .reference import cast_hits

    mask = np.zeros((96, 96), bool)
    mask[20:50, 14:44] = True
    mask[60:80, 50:90] = True
    emap = extrutool.bake(mask, max_distance=16.0)
    quad = _quad_with_uvs(UPRIGHT, 2.0, 1.0)
    camera = _camera(60.0, 20.0, 3.0)
    errors, casts = {}, {}
    for outward, steps in ((0.0, 0), (3.0, 0), (3.0, 2), (3.0, 4)):
        path = tmp_path / f"refine-{outward}.glb"
        extrutool.save_asset(extrutool.apply(quad, emap, depth=0.3, outward=outward), path)
        if outward not in casts:
            casts[outward] = cast_hits(
                emap.to_rgba(8), 16.0, (2.0, 1.0), 0.3, camera, SIZE, outward=outward, samples=800
            )
        hit, truth = casts[outward]
        stats = extrutool.preview_stats(path, size=SIZE, camera=camera, refine_steps=steps)
        covered = stats.image[..., 3] > 0
        walls = covered & hit & (truth > 0)
        assert walls.sum() > 1000 and np.isfinite(stats.hit_depth[covered]).all()
        errors[outward, steps] = float(np.abs(stats.hit_depth[walls] - truth[walls]).mean())
    # The texel walk: measured 0.00036, well inside the reference's own bias (half a sample,
    # 0.000625); a nudge past the wall of 0.03 texel, not 0.01, gives 0.00056.
    assert errors[0.0, 0] <= 0.0005, errors
    # Four bisection steps: measured 0.00157; one step fewer gives 0.00188 (0.0025 passed it).
    assert errors[3.0, 4] <= 0.00175, errors
    assert errors[3.0, 0] > 3 * errors[3.0, 4] and errors[3.0, 2] < errors[3.0, 0], errors
    with pytest.raises(extrutool.UsageError, match="refinement steps"):
        extrutool.preview(path, size=SIZE, camera=camera, refine_steps=17)


def test_primitives_sharing_a_program_keep_their_own_parameters(gl, sheet):
    """Two quads with one feature key (one program) but different colours and depths: each is
    drawn with its own uniforms, exactly as when drawn alone."""
    from extrutool.gltf.extras import DEFAULT_BASE_COLOR, ExtrusionMaterial
    from extrutool.gltf.scene import Scene

    pixels = sheet.to_rgba(8)
    left = builtin.quad().transformed(np.array([[1, 0, 0, -0.6], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))
    right = builtin.quad().transformed(np.array([[1, 0, 0, 0.6], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))

    def extruded(mesh, depth, color):
        material = ExtrusionMaterial(depth=depth, max_distance=sheet.max_distance, map_size=sheet.size)
        return Primitive(mesh, SurfaceMaterial(base_color=color), material, pixels)

    pairs = [
        (
            Primitive(left, SurfaceMaterial(base_color=(1.0, 0.0, 0.0, 1.0))),
            Primitive(right, SurfaceMaterial(base_color=(0.0, 1.0, 0.0, 1.0))),
        ),
        (extruded(left, 0.02, DEFAULT_BASE_COLOR), extruded(right, 0.3, DEFAULT_BASE_COLOR)),
    ]
    camera = _look((0.0, -2.2, 1.6))
    for first, second in pairs:
        together = extrutool.preview(Scene((first, second)), size=SIZE, camera=camera)
        alone = [extrutool.preview(Scene((p,)), size=SIZE, camera=camera) for p in (first, second)]
        for image in alone:
            drawn = image[..., 3] > 0
            assert drawn.sum() > 500
            assert (together[drawn] == image[drawn]).all()


@pytest.fixture(scope="module")
def technique_scenes(tmp_path_factory, sheet):
    """The shape sheet on a unit quad at 8, 30 and 64 steps, and the real solid's coverage."""
    folder = tmp_path_factory.mktemp("techniques")
    quad = _quad_with_uvs(UPRIGHT)
    assets = {}
    for steps in (8, 30, 64):
        assets[steps] = folder / f"steps-{steps}.glb"
        extrutool.save_asset(extrutool.apply(quad, sheet, depth=DEPTH, max_steps=steps), assets[steps])
    face = quad.indices[0]
    solid = mesh_triangles(
        extruded_solid(texel_polygons(sheet.shape), uv_frame(quad.positions[face], quad.uvs[face], DEPTH))
    )
    truths = {}
    for theta in (30.0, 60.0):
        camera = _camera(theta)
        footprint = coverage(quad.positions[quad.indices].reshape(-1, 3), camera, SIZE)
        truths[theta] = (camera, footprint, coverage(solid, camera, SIZE) & footprint)
    return assets, truths


def test_comparison_techniques_against_the_real_solid(gl, technique_scenes):
    """Relief mapping, parallax occlusion mapping, cone and relaxed cone stepping read the shape
    as a height field (nearest: the same solid). Against that real solid each method improves
    with its steps, relaxed cones beat plain ones at a small budget, and extrusion mapping is
    the most accurate from 30 steps on. Measured IoU at 30 / 60 degrees and 8, 30, 64 steps:
    extrusion 0.990 / 0.978, 0.999, 0.9997; relief and POM 0.992 / 0.898, 0.996-0.998,
    0.998-0.999; cone 0.907 / 0.805, 0.938-0.968, 0.930-0.977; relaxed 0.937 / 0.852,
    0.954-0.972, 0.957-0.981."""
    assets, truths = technique_scenes
    scores, iterations = {}, {}
    for steps, path in assets.items():
        for theta, (camera, footprint, truth) in truths.items():
            for technique in ("extrusion", "relief", "pom", "cone", "relaxed-cone"):
                stats = extrutool.preview_stats(path, size=SIZE, camera=camera, technique=technique)
                _assert_sane(stats.image, footprint)
                assert stats.max_iterations <= steps
                scores[technique, steps, theta] = iou(stats.image[..., 3] > 0, truth)
                iterations[technique, steps, theta] = stats.mean_iterations
    others = ("relief", "pom", "cone", "relaxed-cone")
    for theta in truths:
        assert scores["extrusion", 64, theta] >= IOU_TARGET
        assert min(scores["relief", 64, theta], scores["pom", 64, theta]) >= HEIGHT_FIELD_IOU_TARGET
        # Measured 0.930 / 0.977 and 0.957 / 0.981 at 30 / 60 degrees.
        assert scores["cone", 64, theta] >= 0.925 and scores["relaxed-cone", 64, theta] >= 0.955
        for steps in (30, 64):
            assert all(scores["extrusion", steps, theta] > scores[t, steps, theta] for t in others)
        for technique in others:
            assert scores[technique, 64, theta] > scores[technique, 8, theta], (technique, theta)
        # Relaxed cones step farther: better at a small budget, in fewer steps.
        assert scores["relaxed-cone", 8, theta] > scores["cone", 8, theta]
        assert iterations["relaxed-cone", 64, theta] < iterations["cone", 64, theta]


def test_relief_and_pom_share_the_search_and_differ_in_the_refinement(gl, technique_scenes):
    assets, truths = technique_scenes
    camera = truths[60.0][0]
    relief = extrutool.preview_stats(assets[30], size=SIZE, camera=camera, technique="relief")
    pom = extrutool.preview_stats(assets[30], size=SIZE, camera=camera, technique="pom")
    covered = relief.image[..., 3] > 0
    assert (covered == (pom.image[..., 3] > 0)).all()  # the same linear search decides coverage
    walls = covered & (relief.hit_depth > 0.05)
    difference = np.abs(relief.hit_depth[walls] - pom.hit_depth[walls])
    assert walls.sum() > 500 and difference.max() > 1e-3  # binary search and secant land apart
    with pytest.raises(extrutool.UsageError, match="self-shadowing is extrusion mapping's"):
        extrutool.preview(assets[30], size=SIZE, camera=camera, technique="cone", shadows=True)
    with pytest.raises(extrutool.UsageError, match="unknown technique"):
        extrutool.preview(assets[30], size=SIZE, camera=camera, technique="steep")


def test_the_one_read_frame_draws_the_tops_every_technique_starts_from(gl, tmp_path, sheet, technique_scenes):
    """bench render's lower bound, shaders/bench/one_read.frag, reads the map once, where the view ray enters
    it: it covers exactly the pixels each technique settles on the shape's top at its first
    sample (hit depth 0), and nothing else. Were it to read elsewhere, or less than a technique
    must, its time would bound nothing."""
    from extrutool.bench.variants import ONE_READ, VariantRenderer
    from extrutool.gltf.scene import load_scene

    assets, truths = technique_scenes
    # UVs in another unit square, and a map tiled 3 x 2 (not periodic: copies are clamped).
    shifted = tmp_path / "shifted.glb"
    quad = _quad_with_uvs([(u + 2.0, v - 1.0) for u, v in UPRIGHT])
    extrutool.save_asset(extrutool.apply(quad, sheet, depth=DEPTH, tiles=(3, 2)), shifted)
    for path in (assets[30], shifted):
        with VariantRenderer(load_scene(path)) as renderer:
            for theta, (camera, footprint, _) in truths.items():
                settings = extrutool.RenderOptions(size=SIZE, camera=camera)
                read_once = renderer.render_variant(settings, fragment=ONE_READ).image[..., 3] > 0
                assert read_once.sum() > 0.1 * footprint.sum(), theta
                techniques = ("extrusion", "relief", "cone") if path == assets[30] else ("extrusion",)
                for technique in techniques:
                    frame = renderer.render(dataclasses.replace(settings, stats=True, technique=technique))
                    tops = (frame.image[..., 3] > 0) & (frame.hit_depth == 0.0)
                    assert (read_once == tops).all(), (path.name, theta, technique)


def test_the_benchmarks_exact_cast_matches_the_real_solid(gl, sheet):
    """bench render judges every technique by an exact ray cast through the texel solid; it must
    agree with the real solid rasterised (the edge rules of rasterisation differ by a pixel)."""
    from extrutool.bench.truth import cast, quad_frame

    quad = _quad_with_uvs(UPRIGHT)
    face = quad.indices[0]
    solid = mesh_triangles(
        extruded_solid(texel_polygons(sheet.shape), uv_frame(quad.positions[face], quad.uvs[face], DEPTH))
    )
    for theta in (0.0, 30.0, 60.0, 80.0):
        camera = _camera(theta, 20.0)
        truth = cast(
            sheet.shape, quad_frame(quad.positions[face], quad.uvs[face], quad.normals[0], DEPTH), camera, SIZE
        )
        footprint = coverage(quad.positions[quad.indices].reshape(-1, 3), camera, SIZE)
        rasterised = coverage(solid, camera, SIZE) & footprint
        assert rasterised.sum() > 3000 and iou(truth.hit, rasterised) >= 0.999, theta
        assert np.isfinite(truth.depth[truth.hit]).all() and (truth.depth[truth.hit] <= 1.0).all()
        assert np.isnan(truth.depth[~truth.hit]).all()
        # Its normals are the faces of the real solid's (rasterised with a depth test).
        real = visible_normals(solid, camera, SIZE)
        both = truth.hit & np.isfinite(real[..., 0])
        angles = np.degrees(np.arccos(np.clip(np.sum(truth.normal[both] * real[both], axis=-1), -1.0, 1.0)))
        assert np.mean(angles < 1.0) >= 0.998, theta


@pytest.mark.parametrize("outward", [0.0, 2.0])
def test_uvs_in_another_unit_square_render_the_same(gl, tmp_path, outward):
    """A map that does not repeat, on UVs shifted by whole units (glTF allows any UV range):
    the same picture. Its bilinear reads (wall normals, the outward level set) are made within
    the copy the hit lies in; clamping absolute coordinates would read only the edge texels."""
    emap = extrutool.bake(builtin.shape_sheet_image(128))
    camera = _camera(40.0, 20.0)
    images = []
    for shift in (0.0, 1.0, -1.0, 3.0):
        quad = _quad_with_uvs([(u + shift, v - shift) for u, v in UPRIGHT])
        path = tmp_path / f"shifted-{shift:g}.glb"
        extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH, outward=outward), path)
        images.append(extrutool.preview(path, size=SIZE, camera=camera))
    covered = images[0][..., 3] > 0
    assert 0.05 < covered.mean() < 0.9
    for image in images[1:]:
        differs = np.abs(image.astype(int) - images[0].astype(int)).max(axis=-1) > 2
        assert differs.mean() < 1e-3, differs.mean()


def test_an_outward_width_below_half_a_level_keeps_the_shape(gl, tmp_path):
    """8-bit distances are read half a level up, but shape texels (0) are not: a width smaller
    than that still draws the shape (the level set that far from the shape's texel centres, a
    little inside its texel squares), never nothing; and the solid only grows with the width."""
    emap = extrutool.bake(builtin.shape_sheet_image(128))  # levels of 64/255 texel: bias 0.125
    quad = _quad_with_uvs(UPRIGHT)
    covered = {}
    for outward in (0.0, 0.05, 0.1, 0.5, 1.0):
        path = tmp_path / f"outward-{outward:g}.glb"
        extrutool.save_asset(extrutool.apply(quad, emap, depth=DEPTH, outward=outward), path)
        covered[outward] = extrutool.preview(path, size=SIZE, camera=_camera(30.0))[..., 3] > 0
    assert covered[0.05].sum() > 0.85 * covered[0.0].sum()  # measured 0.89
    for smaller, larger in ((0.05, 0.1), (0.1, 0.5), (0.5, 1.0)):
        assert (covered[smaller] & ~covered[larger]).mean() < 1e-4
    assert (covered[0.0] & ~covered[1.0]).mean() < 1e-4  # a texel out covers the texel squares


def test_magnified_texels_skip_no_corner(gl, tmp_path):
    """A ray leaving its texel near a corner visits the texel between the two edges it crosses:
    stepping a whole nudge past the first edge crossed both and skipped that sliver of wall, a
    crack of see-through pixels where one texel covers hundreds (a close view of a tiny map)."""
    from .reference import cast_hits

    y, x = np.mgrid[0:8, 0:8] + 0.5
    radius = np.hypot(x - 4.0, y - 4.0)
    emap = extrutool.bake((radius > 2.0) & (radius < 3.2))
    path = tmp_path / "magnified.glb"
    extrutool.save_asset(extrutool.apply(builtin.quad(1.0, 1.0), emap, depth=0.1), path)
    for distance, theta in ((0.1, 70.0), (0.2, 75.0)):
        t = math.radians(theta)
        target = np.array([0.15, 0.0, 0.0])
        eye = target + distance * np.array([math.sin(t) * 0.8, math.sin(t) * 0.6, math.cos(t)])
        camera = Camera(tuple(eye), tuple(target), (0.0, 1.0, 0.0), fov_deg=40.0, near=0.005, far=10.0)
        shown = extrutool.preview(path, size=SIZE, camera=camera)[..., 3] > 0
        hit = cast_hits(emap.to_rgba(8), 16.0, (1.0, 1.0), 0.1, camera, SIZE, samples=1600)[0]
        assert hit.sum() > 10000
        assert np.count_nonzero(hit & ~shown) <= 5  # 77 see-through pixels before the fix
        assert np.count_nonzero(shown & ~hit) <= 10


def test_a_convex_shape_casts_no_shadow_on_its_own_lit_walls(gl, tmp_path):
    """A lone slanted bar is convex: nothing can shadow a wall of it that faces the light. The
    march's shape is a staircase of texels, though, and a shadow ray from right at a slanted wall
    met the next step of it, striping lit walls (one stripe per texel step); shadow rays start
    clear of their own wall's steps."""
    size = 256
    y, x = np.mgrid[0:size, 0:size] + 0.5
    angle = math.radians(27.0)
    along = (x - size / 2) * math.cos(angle) + (y - size / 2) * math.sin(angle)
    across = -(x - size / 2) * math.sin(angle) + (y - size / 2) * math.cos(angle)
    emap = extrutool.bake(((np.abs(along) < 90) & (np.abs(across) < 14)).astype(float))
    path = tmp_path / "bar.glb"
    extrutool.save_asset(extrutool.apply(_quad_with_uvs(UPRIGHT), emap, depth=0.08), path)
    camera = _camera(50.0, 250.0, 1.6)
    light = (0.35, -0.75, 0.55)
    lit = extrutool.preview(path, size=SIZE, camera=camera, light=light).astype(int)
    shadowed = extrutool.preview(path, size=SIZE, camera=camera, light=light, shadows=True).astype(int)
    normals = extrutool.preview(path, size=SIZE, camera=camera, debug="normals").astype(float)[..., :3] / 127.5 - 1.0
    depth = extrutool.preview(path, size=SIZE, camera=camera, debug="depth")[..., 0]
    facing = normals @ (np.asarray(light) / np.linalg.norm(light)) > 0.2
    walls = (lit[..., 3] > 0) & (depth > 0) & facing
    assert walls.sum() > 500, "the view must show the walls that face the light"
    darkened = (lit[..., 0] - shadowed[..., 0] > 2) & walls
    assert darkened.sum() <= 0.005 * walls.sum(), f"{darkened.sum()} of {walls.sum()} lit wall pixels shadowed"


def test_the_floor_is_shadowed_by_the_walls_as_a_cpu_shadow_cast_says(gl, tmp_path):
    """With a floor and ``--shadows``, floor points a ray to the light leaves blocked (by a bar,
    or by the floor's rim on the quad's edge) lose the light's share, and no others."""
    from .reference import cast_floor_shadows

    mask = np.zeros((96, 96), bool)
    for left in range(14, 86, 16):
        mask[24:72, left : left + 5] = True
    emap = extrutool.bake(mask)
    path = tmp_path / "floor-shadows.glb"
    depth = 0.12
    extrutool.save_asset(extrutool.apply(_quad_with_uvs(UPRIGHT), emap, depth=depth, floor=True), path)
    camera = _camera(35.0, 100.0, 1.8)
    light = (-0.7, 0.2, 0.6)
    shaded = extrutool.preview(path, size=SIZE, camera=camera, light=light, shadows=True).astype(int)
    unshadowed = extrutool.preview(path, size=SIZE, camera=camera, light=light).astype(int)
    floor, shadowed = cast_floor_shadows(emap.to_rgba(8), (1.0, 1.0), depth, camera, SIZE, light)
    stats = extrutool.preview_stats(path, size=SIZE, camera=camera)
    judged = floor & (stats.hit_depth > 0.999)  # the floor by both accounts
    assert judged.sum() > 3000
    dark = unshadowed[..., 0] - shaded[..., 0] > 2
    agreement = (dark[judged] == shadowed[judged]).mean()
    # Measured 0.9999; the light's direction tilted 2 degrees for the shadow rays scores 0.9923.
    assert 0.15 < shadowed[judged].mean() < 0.85 and agreement >= 0.998, (shadowed[judged].mean(), agreement)
