"""The preview against real extruded geometry rasterised with the same camera.

A 2 m x 1 m quad, tilted and turned in the world, carries the shape sheet (a ring with a hole,
the letter A, bars down to 8 texels wide) baked at 2048 x 2048 with a 0.1 m depth. Coverage
(alpha) inside the quad's footprint must match the real extrusion's with intersection-over-union
>= 0.995 from 0 to 70 degrees off the normal and >= 0.98 at 80 degrees, and the walls' normals
must be within 5 degrees of the real walls' on average. Non-square world texels (2 m over the
map's width one way, 1 m the other) make the test fail if the march ignores the face's
world-per-UV scale.

The map's resolution matters: the polygons are rasterised into texels, and at 512 x 512 (texels
of 1-2 image pixels here) that alone caps the IoU at 0.983-0.994; the march itself is held to
0.995 against the texel-exact shape in test_render.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera
from extrutool.core.frames import uv_derivatives
from extrutool.demo import builtin

from .groundtruth import coverage, extruded_solid, iou, mesh_triangles, uv_frame, visible_normals

QUAD_WIDTH, QUAD_HEIGHT, DEPTH = 2.0, 1.0, 0.1
MAP_SIZE = 2048
IMAGE_SIZE = (400, 400)
IOU_TARGET = 0.995  # up to 70 degrees: measured 0.9950-0.9982 (the bake's sub-texel outline)
#: At 80 degrees: measured 0.9976 and 0.9989. A 40-step budget for the march (not 64) scores
#: 0.9907 at 80deg-az60, and would pass a bound of 0.98.
GRAZING_IOU_TARGET = 0.995
#: Mean angle to the real walls: measured 1.46-1.85 degrees over the six cases (texel normals
#: the higher). Wall normals turned 3 degrees about the surface normal average 3.4-5.3 (four
#: of the six cases pass a 5 degree bound).
WALL_NORMAL_TARGET_DEG = 2.5
#: Real walls shaded as walls: measured 0.998-0.999 of them.
WALL_AGREEMENT = 0.99
#: Top faces against the polygon's normal: measured 0.26 degrees at most (8-bit normals).
TOP_NORMAL_TARGET_DEG = 0.5
VIEWS = [(0.0, 0.0), (20.0, 30.0), (45.0, 120.0), (45.0, 300.0), (70.0, 210.0), (70.0, 20.0)]
STEEP_VIEWS = [(80.0, 60.0), (80.0, 250.0)]


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp, cr, sr = (f(math.radians(a)) for a in (yaw, pitch, roll) for f in (math.cos, math.sin))
    yaw_m = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    pitch_m = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    roll_m = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return yaw_m @ pitch_m @ roll_m


ROTATION = _rotation(35.0, -50.0, 20.0)
TRANSLATION = np.array([0.3, -0.2, 0.5])


@pytest.fixture(scope="module")
def scene_setup(tmp_path_factory):
    polygons = builtin.shape_sheet()
    mask = builtin.rasterize(polygons, MAP_SIZE, MAP_SIZE)
    place = np.eye(4)
    place[:3, :3], place[:3, 3] = ROTATION, TRANSLATION
    quad = builtin.quad(QUAD_WIDTH, QUAD_HEIGHT).transformed(place)
    asset_path = tmp_path_factory.mktemp("gt") / "quad.glb"
    extrutool.save_asset(extrutool.apply(quad, extrutool.bake(mask), depth=DEPTH), asset_path)

    # The frame of the real geometry is solved from the quad's vertices, not by the code under test.
    face = quad.indices[0]
    solid = mesh_triangles(extruded_solid(polygons, uv_frame(quad.positions[face], quad.uvs[face], DEPTH)))
    normal = ROTATION @ np.array([0.0, 0.0, 1.0])
    footprint = quad.positions[quad.indices].reshape(-1, 3)
    return asset_path, solid, footprint, normal


def _view_ids(views):
    return [f"{t:g}deg-az{p:g}" for t, p in views]


def _camera(theta: float, phi: float, normal: np.ndarray) -> Camera:
    t, p = math.radians(theta), math.radians(phi)
    local = np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
    centre = TRANSLATION
    eye = centre + ROTATION @ local * 3.2
    up = ROTATION @ np.array([0.0, 1.0, 0.0])
    return Camera(tuple(eye), tuple(centre), tuple(up), fov_deg=40.0, near=0.5, far=10.0)


def _coverage_iou(scene_setup, theta: float, phi: float) -> tuple[float, int]:
    asset_path, solid, footprint, normal = scene_setup
    camera = _camera(theta, phi, normal)
    rendered = extrutool.preview(asset_path, size=IMAGE_SIZE, camera=camera)
    inside_quad = coverage(footprint, camera, IMAGE_SIZE)
    lit = rendered[rendered[..., 3] > 0][:, :3]
    assert lit.min() >= 50 and lit.max() <= 205, "shading outside the light's range (a NaN normal?)"
    truth = coverage(solid, camera, IMAGE_SIZE) & inside_quad
    hit = rendered[..., 3] > 0
    assert not (hit & ~inside_quad).any(), "the preview drew outside the quad's footprint"
    return iou(hit, truth), int(np.count_nonzero(truth))


@pytest.mark.parametrize(("theta", "phi"), VIEWS + STEEP_VIEWS, ids=_view_ids(VIEWS + STEEP_VIEWS))
def test_coverage_matches_real_extrusion(gl, scene_setup, theta, phi):
    score, truth_pixels = _coverage_iou(scene_setup, theta, phi)
    assert truth_pixels > 2000, "the view must actually show the shapes"
    target = IOU_TARGET if theta <= 70.0 else GRAZING_IOU_TARGET
    assert score >= target, f"coverage IoU {score:.4f} at {theta} degrees off the normal"


def _decoded_normals(rendered: np.ndarray) -> np.ndarray:
    normals = rendered[..., :3].astype(np.float64) / 255.0 * 2.0 - 1.0
    return normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-9)


NORMAL_VIEWS = [(45.0, 120.0), (70.0, 20.0), (80.0, 250.0)]


@pytest.mark.parametrize("wall_normals", ["bilinear", "texel"])
@pytest.mark.parametrize(("theta", "phi"), NORMAL_VIEWS, ids=_view_ids(NORMAL_VIEWS))
def test_wall_normals_match_real_walls(gl, scene_setup, theta, phi, wall_normals):
    """Walls are shaded from the stored gradient, read again at the hit or taken from the texel
    the march met the wall in: within 2.5 degrees of the real walls on average either way, and
    top faces the polygon's normal."""
    asset_path, solid, footprint, normal = scene_setup
    camera = _camera(theta, phi, normal)
    rendered = extrutool.preview(asset_path, size=IMAGE_SIZE, camera=camera, debug="normals", wall_normals=wall_normals)
    truth = visible_normals(solid, camera, IMAGE_SIZE)
    both = (rendered[..., 3] > 0) & np.isfinite(truth[..., 0]) & coverage(footprint, camera, IMAGE_SIZE)
    ours = _decoded_normals(rendered)
    truth_wall = np.abs(truth @ normal) < 0.5
    our_wall = np.abs(ours @ normal) < 0.5
    walls = both & truth_wall
    assert walls.sum() > 500, "the view must show walls"
    agree = walls & our_wall
    assert agree.sum() >= WALL_AGREEMENT * walls.sum(), (
        f"real walls drawn as top faces: {1 - agree.sum() / walls.sum():.4f}"
    )
    angles = np.degrees(np.arccos(np.clip(np.sum(ours[agree] * truth[agree], axis=-1), -1.0, 1.0)))
    assert angles.mean() <= WALL_NORMAL_TARGET_DEG, f"wall normals off by {angles.mean():.2f} degrees on average"
    tops = both & ~truth_wall & ~our_wall
    top_error = np.degrees(np.arccos(np.clip(ours[tops] @ normal, -1.0, 1.0)))
    assert top_error.max() <= TOP_NORMAL_TARGET_DEG, (
        f"a top face is {top_error.max():.2f} degrees off the polygon's normal"
    )


def test_texel_wall_normals_change_the_walls_alone(gl, scene_setup):
    """The two sources of wall normals march alike: the same pixels covered, the same top faces;
    the walls' normals differ (so the option reaches the shader)."""
    asset_path, _, _, normal = scene_setup
    camera = _camera(70.0, 20.0, normal)
    shown = {
        source: extrutool.preview(asset_path, size=IMAGE_SIZE, camera=camera, debug="normals", wall_normals=source)
        for source in ("bilinear", "texel")
    }
    assert np.array_equal(shown["bilinear"][..., 3], shown["texel"][..., 3])
    walls = (shown["bilinear"][..., 3] > 0) & (np.abs(_decoded_normals(shown["bilinear"]) @ normal) < 0.5)
    differ = np.abs(shown["bilinear"].astype(int) - shown["texel"]).max(axis=-1) > 2
    assert differ[walls].mean() > 0.01  # measured 0.055 (a 2048² map: the texels are small)
    assert not differ[(shown["bilinear"][..., 3] > 0) & ~walls].any()  # top faces: the polygon's normal


def test_ignoring_the_world_per_uv_scale_fails_the_check(gl, scene_setup, monkeypatch):
    """The check has teeth: unit tangents (the classic bug) must push the IoU below the target."""

    def unit_tangents(positions, uvs, indices):
        dpdu, dpdv = uv_derivatives(positions, uvs, indices)
        unit = lambda v: v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)  # noqa: E731
        return unit(dpdu), unit(dpdv)

    monkeypatch.setattr("extrutool.render.renderer.uv_derivatives", unit_tangents)
    scores = [_coverage_iou(scene_setup, theta, phi)[0] for theta, phi in VIEWS if theta >= 45.0]
    assert min(scores) < IOU_TARGET, f"broken tangents still scored {scores}"
