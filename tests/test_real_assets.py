"""Real assets look like themselves (issue 17): the preview of stand-ins for the public samples a
new user tries (tests/real_assets.py: a textured box, a skinned limb, a truck, an unwrapped curved
surface) as golden images through the project's pytest plugin, a change to any one texture (or to
a texture transform) caught by those goldens, and checks against facts the renderer does not
produce: where the texture's cells, the grille's holes, the lamps' colour and the limb's bind-pose
silhouette must appear, projected or rasterised independently.

The goldens are llvmpipe renders in tests/goldens/test_real_assets/; regenerate them with
``python -m pytest tests/test_real_assets.py -k looks_like_itself --extrutool-update-goldens``
and look at each before committing it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera
from extrutool.gltf.document import load_document
from extrutool.gltf.scene import load_scene
from extrutool.testing.goldens import TOLERANCES, compare, read_golden, safe_name
from tests import real_assets
from tests.groundtruth import coverage, iou
from tests.procedural import world_triangles, world_triangles_of
from tests.real_assets import (
    BOX_FACES,
    BOX_SLOTS,
    BUILDERS,
    GLASS,
    GRILLE,
    GRILLE_ALPHA_CUTOFF,
    GRILLE_OFFSET,
    LAMP,
    LAMPS,
    PLAIN_CHECKER_CELLS,
    TRUCK_PARTS,
    WINDSCREEN,
)

GOLDEN_VIEW = "three-quarter"
GOLDEN_SIZE = (160, 120)  # small: the suite runs on two cores
GOLDENS = Path(__file__).parent / "goldens" / Path(__file__).stem
CHECK_SIZE = (320, 240)  # the sanity checks sample single pixels: big enough that none sits on an edge

BOX_CAMERA = Camera(eye=(1.7, 1.4, 2.3), target=(0.0, 0.0, 0.0))
TRUCK_FRONT_CAMERA = Camera(eye=(1.2, 1.1, 4.2), target=(0.0, 0.55, 0.6))
TRUCK_SIDE_CAMERA = Camera(eye=(3.4, 1.5, 1.2), target=(0.0, 0.5, -0.3))
TRUCK_CAMERA = Camera(eye=(2.6, 2.2, 3.4), target=(0.0, 0.45, 0.0))
LIMB_CAMERA = Camera(eye=(1.2, 0.9, 2.0), target=(0.0, 0.5, 0.0))


@pytest.fixture(scope="module")
def assets(tmp_path_factory) -> dict[str, Path]:
    """Each stand-in, written once (validated at the end of the session, as every asset is)."""
    folder = tmp_path_factory.mktemp("real-assets")
    return {name: build(folder / f"{name}.glb") for name, build in BUILDERS.items()}


def render(path: Path, camera: Camera, size: tuple[int, int] = CHECK_SIZE) -> np.ndarray:
    return extrutool.preview(path, camera=camera, size=size)


def pixels_at(camera: Camera, size: tuple[int, int], points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the pixels the world ``points`` project into (row 0 at the top), with
    the camera's own matrices; every point must land inside the image."""
    width, height = size
    points = np.atleast_2d(np.asarray(points, np.float64))
    clip = (
        np.c_[points, np.ones(len(points))] @ camera.with_clip_planes(_around(points)).view_projection(width / height).T
    )
    ndc = clip[:, :2] / clip[:, 3:4]
    columns = np.floor((ndc[:, 0] * 0.5 + 0.5) * width).astype(int)
    rows = np.floor((0.5 - ndc[:, 1] * 0.5) * height).astype(int)
    assert ((columns >= 0) & (columns < width) & (rows >= 0) & (rows < height)).all(), "a point is off the image"
    return rows, columns


def _around(points: np.ndarray) -> np.ndarray:
    """Bounds a little larger than the points' (only for near and far: x and y ignore them)."""
    return np.stack([points.min(axis=0) - 1.0, points.max(axis=0) + 1.0])


def triangles_of(path: Path) -> np.ndarray:
    """The asset's world-space triangles as trimesh reads them (another reader than the
    preview's; it knows nothing of skins, so a skinned mesh comes out in its bind pose)."""
    return world_triangles(path).reshape(-1, 3)


def silhouette_iou(image: np.ndarray, triangles: np.ndarray, camera: Camera) -> float:
    size = (image.shape[1], image.shape[0])
    bounds = np.stack([triangles.min(axis=0), triangles.max(axis=0)])
    return iou(image[..., 3] >= 128, coverage(triangles, camera.with_clip_planes(bounds), size))


def original_golden(name: str) -> np.ndarray:
    """The golden of the unaltered asset (written by test_real_asset_looks_like_itself)."""
    path = GOLDENS / safe_name(f"test_real_asset_looks_like_itself[{name}]") / f"{GOLDEN_VIEW}.png"
    if not path.exists():
        pytest.fail(
            f"no golden {path} to compare with; create it with: python -m pytest "
            f"'tests/test_real_assets.py::test_real_asset_looks_like_itself[{name}]' --extrutool-update-goldens",
            pytrace=False,
        )
    return read_golden(path)


# --- The assets as files -----------------------------------------------------------------------


def test_every_asset_loads_with_its_parts_where_its_nodes_put_them(assets):
    scenes = {name: load_scene(path) for name, path in assets.items()}
    # The truck: body, cab, windscreen, grille, lamps, stripe and four wheels of two primitives.
    counts = {"textured_box": 1, "skinned_mesh": 1, "truck_like": 14, "curved_unwrapped": 1}
    assert {name: len(scene.primitives) for name, scene in scenes.items()} == counts
    np.testing.assert_allclose(scenes["textured_box"].bounds, [[-0.5] * 3, [0.5] * 3], atol=1e-6)
    radius = real_assets.LIMB_RADIUS  # the bind pose: upright, not bent by the animation
    np.testing.assert_allclose(scenes["skinned_mesh"].bounds, [[-radius, 0, -radius], [radius, 1, radius]], atol=1e-6)
    # The mirrored node puts the right-hand hubs as far out as the left-hand ones.
    outer = -real_assets.AXLE_X + real_assets.HUB_OUTSET
    back = real_assets.BODY_CENTRE[2] - real_assets.BODY_EXTENTS[2] / 2
    expected = [[-outer, 0.0, back], [outer, real_assets.CAB_CENTRE[1] + 0.4, real_assets.DECAL_Z]]
    np.testing.assert_allclose(scenes["truck_like"].bounds, expected, atol=1e-6)

    materials = {p.material.name: p.material for p in scenes["truck_like"].primitives}
    assert materials["glass"].alpha_mode == "BLEND" and materials["lamp"].unlit
    assert (materials["grille"].alpha_mode, materials["grille"].alpha_cutoff) == ("MASK", GRILLE_ALPHA_CUTOFF)
    grille = materials["grille"].base_color_texture
    assert grille.tex_coord == 1
    # The transform as a matrix, against the spec's formula evaluated here on the unit vectors.
    corners = real_assets.texture_transform(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    matrix = np.array(grille.transform).reshape(2, 3)
    np.testing.assert_allclose(matrix[:, 2], corners[0], atol=1e-6)
    np.testing.assert_allclose(matrix[:, :2], (corners[1:] - corners[0]).T, atol=1e-6)
    (box,) = scenes["textured_box"].primitives
    assert set(box.material.textures()) == set(BOX_SLOTS)


def test_the_builders_are_deterministic(tmp_path, assets):
    """Goldens compare renders of files rebuilt in every run: the same bytes each time."""
    for name, build in BUILDERS.items():
        assert build(tmp_path / f"{name}.glb").read_bytes() == assets[name].read_bytes(), name


# --- Goldens ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILDERS)
def test_real_asset_looks_like_itself(gl, assets, extrutool_golden, name):
    extrutool_golden.check(assets[name], GOLDEN_VIEW, size=GOLDEN_SIZE)


@pytest.mark.parametrize("slot", ["unchanged", *BOX_SLOTS])
def test_a_change_to_any_box_texture_is_caught(gl, tmp_path, extrutool_golden, slot):
    """Each texture slot's own image, a 16 x 16 patch altered (tests/real_assets.py,
    ``altered_box_texture``): the render no longer passes the original's golden; unaltered, it does."""
    golden = original_golden("textured_box")
    path = real_assets.textured_box(tmp_path / "box.glb", altered_slot=None if slot == "unchanged" else slot)
    (image,) = extrutool_golden.render(path, GOLDEN_VIEW, size=GOLDEN_SIZE).values()
    comparison = compare(golden, image)
    if slot == "unchanged":
        assert comparison.passes(TOLERANCES["default"]), comparison.describe()
    else:
        assert not comparison.passes(TOLERANCES["default"]), f"a changed {slot} texture passes: {comparison.describe()}"


def test_a_change_to_the_grille_texture_offset_is_caught(gl, tmp_path, extrutool_golden):
    """A quarter of a bar's repeat along the transformed v (the bars' direction across the grille)."""
    golden = original_golden("truck_like")
    moved = (GRILLE_OFFSET[0], GRILLE_OFFSET[1] + 0.25)
    path = real_assets.truck_like(tmp_path / "truck.glb", grille_offset=moved)
    (image,) = extrutool_golden.render(path, GOLDEN_VIEW, size=GOLDEN_SIZE).values()
    comparison = compare(golden, image)
    assert not comparison.passes(TOLERANCES["default"]), f"a moved grille texture passes: {comparison.describe()}"


# --- Facts the renderer does not produce ----------------------------------------------------------


def test_the_box_shows_its_checker_on_every_face_it_turns_to_the_camera(gl, assets):
    image = render(assets["textured_box"], BOX_CAMERA).astype(int)
    faces_seen = 0
    for face, (normal, _, _) in enumerate(BOX_FACES):
        if np.dot(normal, np.subtract(BOX_CAMERA.eye, np.multiply(normal, 0.5))) <= 0:
            continue  # turned away
        faces_seen += 1
        for row, column in PLAIN_CHECKER_CELLS:
            point = real_assets.box_face_point(face, *real_assets.checker_cell_uv(row, column))
            (r,), (g,), (b,), (alpha,) = (image[(*pixels_at(BOX_CAMERA, CHECK_SIZE, point), k)] for k in range(4))
            where = f"face {face}, cell {row},{column}: rgb {r, g, b}"
            assert alpha == 255, where
            if real_assets.checker_cell_is_red(row, column):
                assert r > g + 40 and r > b + 40, where
            else:
                assert g > r + 30 and g > b + 30, where
    assert faces_seen == 3


def test_the_glass_blends_over_the_cab_behind_it(gl, tmp_path):
    """BLEND as docs/rendering.md fixes it: ``a glass + (1 - a) behind`` in the sRGB-encoded
    colour, with the glass's own colour taken from a render of the glass alone (straight colour,
    alpha a) and what is behind it from a render without it."""
    full = render(real_assets.truck_like(tmp_path / "truck.glb"), TRUCK_FRONT_CAMERA).astype(float)
    behind = render(real_assets.truck_like(tmp_path / "no-glass.glb", omit=("glass",)), TRUCK_FRONT_CAMERA)
    others = set(TRUCK_PARTS) - {"glass"}
    alone = render(real_assets.truck_like(tmp_path / "glass.glb", omit=others), TRUCK_FRONT_CAMERA).astype(float)
    points = [real_assets.front_rectangle_point(WINDSCREEN, s, t) for s in (0.2, 0.5, 0.8) for t in (0.25, 0.5, 0.75)]
    where = pixels_at(TRUCK_FRONT_CAMERA, CHECK_SIZE, np.array(points))
    alpha = GLASS[3]
    assert (behind[where][:, 3] == 255).all()  # the cab is behind every point
    np.testing.assert_allclose(alone[where][:, 3], alpha * 255, atol=2)
    expected = alpha * alone[where][:, :3] + (1 - alpha) * behind[where][:, :3]
    np.testing.assert_allclose(full[where][:, :3], expected, atol=3)
    # It shows through: what is behind moves the colour away from the glass's own.
    assert np.abs(full[where][:, :3] - alone[where][:, :3]).max(axis=1).min() > 15


def test_the_grille_is_cut_where_its_transformed_texture_is_transparent(gl, tmp_path):
    """MASK with the texture on TEXCOORD_1 under KHR_texture_transform: where the texture's alpha
    (at the UV the extension's formula gives) is below the cutoff, the cab behind shows as if the
    grille were not there; elsewhere the grille covers it."""
    full = render(real_assets.truck_like(tmp_path / "truck.glb"), TRUCK_FRONT_CAMERA).astype(int)
    bare = render(real_assets.truck_like(tmp_path / "no-grille.glb", omit=("grille",)), TRUCK_FRONT_CAMERA)
    points = np.array(
        [real_assets.front_rectangle_point(GRILLE, s, t) for s in np.linspace(0.03, 0.97, 48) for t in (0.3, 0.5, 0.7)]
    )
    texture_uv = real_assets.texture_transform(real_assets.grille_uv1(points))
    # Only points well inside a bar or a slot: filtering blurs the alpha near their edges.
    phase = np.mod(texture_uv[:, 1], 1.0)
    solid, hole = (np.abs(phase - 0.25) < 0.1), (np.abs(phase - 0.75) < 0.1)
    assert (real_assets.grille_alpha(*texture_uv[solid].T) == 1).all() and not real_assets.grille_alpha(
        *texture_uv[hole].T
    ).any()
    assert solid.sum() >= 12 and hole.sum() >= 12
    where = pixels_at(TRUCK_FRONT_CAMERA, CHECK_SIZE, points)
    difference = np.abs(full[where][:, :3] - bare[where][:, :3].astype(int)).sum(axis=1)
    assert difference[hole].max() <= 6, f"the grille covers its holes at {points[hole][difference[hole] > 6]}"
    assert difference[solid].min() > 60, f"the grille has holes at {points[solid][difference[solid] <= 60]}"


def test_unlit_lamps_show_their_base_colour(gl, assets):
    image = render(assets["truck_like"], TRUCK_FRONT_CAMERA).astype(int)
    points = [real_assets.front_rectangle_point(lamp, s, t) for lamp in LAMPS for s in (0.3, 0.7) for t in (0.3, 0.7)]
    colours = image[pixels_at(TRUCK_FRONT_CAMERA, CHECK_SIZE, np.array(points))]
    expected = np.round(real_assets.srgb_encode(LAMP[:3]) * 255)
    assert np.abs(colours[:, :3] - expected).max() <= 2, (colours[:, :3], expected)
    assert (colours[:, 3] == 255).all()


def test_the_stripe_shows_its_vertex_colours(gl, assets):
    """COLOR_0 yellow at the stripe's front end, blue at its back, on a white material."""
    image = render(assets["truck_like"], TRUCK_SIDE_CAMERA).astype(int)
    points = np.array([real_assets.stripe_point(0.9, 0.5), real_assets.stripe_point(0.1, 0.5)])
    (front, back) = image[pixels_at(TRUCK_SIDE_CAMERA, CHECK_SIZE, points)]
    assert front[0] > front[2] + 60 and front[1] > front[2] + 30, front
    assert back[2] > back[0] + 60, back


def test_the_mirrored_wheels_turn_their_hubs_outwards(gl, assets):
    """The right-hand wheels are the left-hand nodes under scale (-1, 1, 1): seen from either
    side, each wheel's centre is its chrome hub, not the rubber behind it."""
    for side in (-1.0, 1.0):
        camera = Camera(eye=(3.0 * side, 0.5, 0.2), target=(0.0, real_assets.AXLE_Y, 0.0))
        image = render(assets["truck_like"], camera).astype(int)
        hubs = [
            (side * (-real_assets.AXLE_X + real_assets.HUB_OUTSET), real_assets.AXLE_Y, z) for z in real_assets.AXLE_Z
        ]
        colours = image[pixels_at(camera, CHECK_SIZE, np.array(hubs))]
        rims = [
            (side * (-real_assets.AXLE_X + real_assets.WHEEL_HALF_WIDTH), real_assets.AXLE_Y + 0.18, z)
            for z in real_assets.AXLE_Z
        ]
        rubber = image[pixels_at(camera, CHECK_SIZE, np.array(rims))]
        assert (colours[:, :3].mean(axis=1) > rubber[:, :3].mean(axis=1) + 50).all(), (side, colours, rubber)


def test_the_truck_stands_where_its_node_tree_puts_it(gl, assets):
    """Silhouette against the triangles trimesh places with the same node tree (hierarchy, the
    mirrored node, rotations): the glass and the grille's holes lie over the cab, so they do not
    change it."""
    image = render(assets["truck_like"], TRUCK_CAMERA)
    assert silhouette_iou(image, triangles_of(assets["truck_like"]), TRUCK_CAMERA) > 0.98


def _bent_limb(degrees: float) -> np.ndarray:
    """The limb's triangles skinned with the elbow bent round Z by ``degrees`` (linear blend
    skinning, done here), for the animation's first pose."""
    arrays = real_assets.limb_arrays()
    positions = arrays["positions"].astype(np.float64)
    t = math.radians(degrees)
    turn = np.array([[math.cos(t), -math.sin(t), 0.0], [math.sin(t), math.cos(t), 0.0], [0.0, 0.0, 1.0]])
    elbow = np.array([0.0, real_assets.ELBOW_HEIGHT, 0.0])
    bent = (positions - elbow) @ turn.T + elbow  # joint * inverse bind: about the elbow
    weight = arrays["weights"][:, 1:2].astype(np.float64)
    skinned = (1 - weight) * positions + weight * bent
    return skinned[arrays["faces"]].reshape(-1, 3)


def test_the_skinned_limb_renders_in_its_bind_pose(gl, assets):
    image = render(assets["skinned_mesh"], LIMB_CAMERA, (160, 160))
    assert silhouette_iou(image, triangles_of(assets["skinned_mesh"]), LIMB_CAMERA) > 0.98
    # The check tells poses apart: the animation's first key would fail it.
    assert silhouette_iou(image, _bent_limb(real_assets.ELBOW_KEYS_DEG[0]), LIMB_CAMERA) < 0.9


def test_the_unwrapped_stand_keeps_its_shape_and_has_an_atlas(gl, assets):
    path = assets["curved_unwrapped"]
    document = load_document(path)
    (primitive,) = document.gltf.meshes[0].primitives
    atlas = document.read(primitive.attributes.TEXCOORD_1)
    assert atlas.min() >= 0.0 and atlas.max() <= 1.0 and np.ptp(atlas, axis=0).min() > 0.5
    arrays = real_assets.stand_arrays()
    np.testing.assert_allclose(
        world_triangles(path), world_triangles_of(arrays["positions"], arrays["faces"]), atol=1e-5
    )
    camera = Camera(eye=(1.1, 1.0, 1.6), target=(0.0, 0.45, 0.0))
    image = render(path, camera, (160, 160))
    assert silhouette_iou(image, triangles_of(path), camera) > 0.98
