"""The camera's conventions, pinned on non-square images against pixel positions worked out by
hand from the definitions (docs/cli.md, docs/rendering.md): ``fov`` is the vertical field of
view, the aspect is width / height, ``up`` rolls the image, row 0 is the top, pixel centres sit
at + 0.5, and a texture's texel (0, 0) (the top-left of its image) shows where UV (0, 0) is.

The scenes are small unlit squares ("markers") in the plane z = 0, seen from the +Z axis, so
every marker keeps its shape and the centroid of its pixels is the projection of its centre.
Nothing here uses the camera code under test to say where a marker should land; the oracle's
own camera (tests/camera_math.py) is checked against the same arithmetic.
"""

from __future__ import annotations

import math
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera

from .brdf_reference import NEAREST, Material, MeshPrimitive, PbrScene, Texture, TextureSlot
from .camera_math import pixel_positions, pixel_rays
from .formats import png_chunks
from .pbr_assets import quad, write_scene

DISTANCE = 5.0  # the eye on +Z, this far from the marker plane z = 0
FOV_DEG = 40.0
#: Half the height of the view at the marker plane: tan(fov / 2) at unit distance, times it.
HALF_HEIGHT = DISTANCE * math.tan(math.radians(FOV_DEG) / 2.0)
SIZES = [(160, 90), (90, 160)]
#: A marker's centroid may sit this far (pixels) from its exact projection: the rasteriser
#: draws whole pixels, and each edge of a marker moves its centroid by at most half a pixel.
CENTROID_SLACK_PX = 0.5

RED, GREEN, BLUE, YELLOW, MAGENTA = (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1)


def _marker(
    centre: tuple[float, float, float], color: tuple[int, int, int], half: tuple[float, float]
) -> MeshPrimitive:
    """An unlit square facing +Z: ``half`` its half width and height (world units)."""
    material = Material(base_color=(*map(float, color), 1.0), unlit=True, double_sided=True)
    return quad(material, centre=centre, u_axis=(2 * half[0], 0.0, 0.0), up_axis=(0.0, 2 * half[1], 0.0), cells=1)


def _render(tmp_path: Path, primitives: list[MeshPrimitive], camera: Camera, size: tuple[int, int]) -> np.ndarray:
    path = write_scene(PbrScene(tuple(primitives)), tmp_path / "markers.glb")
    return extrutool.preview(path, size=size, camera=camera)


def _pixels_of(image: np.ndarray, color: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the drawn pixels of one pure colour (unlit 0 and 1 stay 0 and 255)."""
    rgb = image[..., :3].astype(int)
    want = np.asarray(color) * 255
    match = (image[..., 3] > 0) & (np.abs(rgb - want) <= 8).all(axis=-1)
    return np.nonzero(match)


def _centroid(image: np.ndarray, color: tuple[int, int, int]) -> tuple[float, float]:
    """(column, row) of the colour's pixel centres: pixel (c, r) has its centre at c + 0.5, r + 0.5."""
    rows, columns = _pixels_of(image, color)
    assert len(rows) > 0, f"marker {color} not drawn"
    return float(columns.mean() + 0.5), float(rows.mean() + 0.5)


def _assert_at(image: np.ndarray, color: tuple[int, int, int], expected: tuple[float, float]) -> None:
    found = _centroid(image, color)
    assert abs(found[0] - expected[0]) <= CENTROID_SLACK_PX and abs(found[1] - expected[1]) <= CENTROID_SLACK_PX, (
        f"marker {color} at (column, row) {found}, expected {expected}"
    )


def _front_camera(up: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> Camera:
    return Camera((0.0, 0.0, DISTANCE), (0.0, 0.0, 0.0), up, FOV_DEG, near=1.0, far=10.0)


def _framing_markers(size: tuple[int, int]) -> tuple[list[MeshPrimitive], dict[tuple[int, int, int], tuple]]:
    """Markers placed by fractions of the view, and where each lands by hand: a point at
    (x, y, 0) is at NDC (x / half_width, y / half_height), which is pixel
    ((ndc_x + 1) / 2 * W, (1 - ndc_y) / 2 * H)."""
    width, height = size
    half_width = HALF_HEIGHT * width / height  # the aspect widens the view, never the fov
    world_per_pixel = 2.0 * HALF_HEIGHT / height  # square pixels: the same along x
    small = (3.25 * world_per_pixel, 3.25 * world_per_pixel)
    markers = [
        _marker((0.0, 0.75 * HALF_HEIGHT, 0.0), RED, small),  # ndc (0, 0.75): row H / 8
        _marker((0.75 * half_width, 0.0, 0.0), GREEN, small),  # ndc (0.75, 0): column 7 W / 8
        _marker((-0.5 * half_width, -0.5 * HALF_HEIGHT, 0.0), BLUE, small),  # ndc (-0.5, -0.5)
    ]
    expected = {
        RED: (width / 2, height / 8),
        GREEN: (7 * width / 8, height / 2),
        BLUE: (width / 4, 3 * height / 4),
    }
    return markers, expected


@pytest.mark.parametrize("size", SIZES, ids=["160x90", "90x160"])
def test_vertical_fov_and_aspect_place_markers_where_the_definitions_say(gl, tmp_path, size):
    width, height = size
    markers, expected = _framing_markers(size)
    world_per_pixel = 2.0 * HALF_HEIGHT / height
    # A marker centred at fov / 2 above the axis sits on the top edge: only its lower half shows,
    # rows 0 to 3 (its lower edge 4.25 pixels down). One at the horizontal half-angle
    # atan(tan(fov / 2) * W / H) sits on the right edge: columns W - 4 to W - 1.
    straddling = 4.25 * world_per_pixel
    markers.append(_marker((0.0, HALF_HEIGHT, 0.0), YELLOW, (3 * world_per_pixel, straddling)))
    markers.append(_marker((HALF_HEIGHT * width / height, 0.0, 0.0), MAGENTA, (straddling, 3 * world_per_pixel)))
    image = _render(tmp_path, markers, _front_camera(), size)
    assert image.shape == (height, width, 4)
    for color, position in expected.items():
        _assert_at(image, color, position)
    rows, columns = _pixels_of(image, YELLOW)
    assert sorted(set(rows.tolist())) == [0, 1, 2, 3], "the top edge is not at fov / 2"
    assert abs(columns.mean() + 0.5 - width / 2) <= CENTROID_SLACK_PX
    rows, columns = _pixels_of(image, MAGENTA)
    assert sorted(set(columns.tolist())) == list(range(width - 4, width)), "the right edge is not at the aspect"
    assert abs(rows.mean() + 0.5 - height / 2) <= CENTROID_SLACK_PX


@pytest.mark.parametrize("size", SIZES, ids=["160x90", "90x160"])
def test_up_vector_rolls_the_image(gl, tmp_path, size):
    """Up tilted 30 degrees towards +X: the camera's right is forward x up = (cos a, -sin a, 0)
    and its up (sin a, cos a, 0), so world +Y shows up and to the left, world +X down-right."""
    width, height = size
    a = math.radians(30.0)
    half_width = HALF_HEIGHT * width / height
    world_per_pixel = 2.0 * HALF_HEIGHT / height
    small = (3.0 * world_per_pixel, 3.0 * world_per_pixel)
    reach = 0.6 * min(HALF_HEIGHT, half_width)
    markers = [_marker((0.0, reach, 0.0), RED, small), _marker((reach, 0.0, 0.0), GREEN, small)]
    image = _render(tmp_path, markers, _front_camera((math.sin(a), math.cos(a), 0.0)), size)

    def pixel(x_camera: float, y_camera: float) -> tuple[float, float]:
        return ((x_camera / half_width + 1) / 2 * width, (1 - y_camera / HALF_HEIGHT) / 2 * height)

    _assert_at(image, RED, pixel(-reach * math.sin(a), reach * math.cos(a)))
    _assert_at(image, GREEN, pixel(reach * math.cos(a), reach * math.sin(a)))


def test_texel_zero_shows_where_uv_zero_is(gl, tmp_path):
    """glTF's UV origin is the image's top-left texel. The quad's UVs are turned half round
    (UV (0, 0) at its lower right, u running left, v running up), so a renderer that flipped v
    or u, or read the image bottom-up, puts another texel's colour there."""
    size = (160, 90)
    width, height = size
    texels = np.zeros((2, 2, 4), np.uint8)  # rows top-down as stored in the PNG
    texels[0, 0], texels[0, 1] = (255, 0, 0, 255), (0, 255, 0, 255)  # v in [0, 0.5): u < 0.5, u >= 0.5
    texels[1, 0], texels[1, 1] = (0, 0, 255, 255), (255, 255, 0, 255)
    slot = TextureSlot(Texture(texels, mag_filter=NEAREST, min_filter=NEAREST))
    material = Material(unlit=True, double_sided=True, base_color_texture=slot)
    s = 0.8 * HALF_HEIGHT  # the quad's half size, well inside the view
    positions = [(s, -s, 0.0), (-s, -s, 0.0), (-s, s, 0.0), (s, s, 0.0)]
    uvs = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    square = MeshPrimitive(positions, [(0.0, 0.0, 1.0)] * 4, [(0, 1, 2), (0, 2, 3)], material, (uvs,))
    image = _render(tmp_path, [square], _front_camera(), size)
    # Each texel covers a quarter of the quad; the quarter's centre is at x, y = +-s / 2.
    half_width = HALF_HEIGHT * width / height

    def pixel(x: float, y: float) -> tuple[float, float]:
        return ((x / half_width + 1) / 2 * width, (1 - y / HALF_HEIGHT) / 2 * height)

    _assert_at(image, RED, pixel(s / 2, -s / 2))  # texel (0, 0): UV near (0, 0), lower right
    _assert_at(image, GREEN, pixel(-s / 2, -s / 2))  # u beyond 0.5: to the left
    _assert_at(image, BLUE, pixel(s / 2, s / 2))  # v beyond 0.5: upwards
    _assert_at(image, YELLOW, pixel(-s / 2, s / 2))


def _decode_png(path: Path) -> np.ndarray:
    """An 8-bit RGB or RGBA, non-interlaced PNG as H x W x C (row 0 the file's first row),
    decoded here so that the image's row order is read by code the renderer does not share."""
    chunks = png_chunks(path.read_bytes())
    assert chunks, f"{path} is not a PNG"
    header = struct.unpack(">IIBBBBB", dict(chunks)[b"IHDR"])
    compressed = b"".join(body for kind, body in chunks if kind == b"IDAT")
    width, height, depth, color_type, _, _, interlace = header
    assert depth == 8 and color_type in (2, 6) and interlace == 0, header
    channels = 4 if color_type == 6 else 3
    raw = np.frombuffer(zlib.decompress(compressed), np.uint8).reshape(height, 1 + width * channels)
    rows = np.zeros((height, width * channels), np.int32)
    for r in range(height):
        kind, line = raw[r, 0], raw[r, 1:].astype(np.int32)
        previous = rows[r - 1] if r else np.zeros_like(line)
        out = np.zeros_like(line)
        for i in range(len(line)):
            left = out[i - channels] if i >= channels else 0
            up = previous[i]
            corner = previous[i - channels] if i >= channels else 0
            if kind == 0:
                predictor = 0
            elif kind == 1:
                predictor = left
            elif kind == 2:
                predictor = up
            elif kind == 3:
                predictor = (left + up) // 2
            else:
                p = left + up - corner
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - corner)
                predictor = left if pa <= pb and pa <= pc else (up if pb <= pc else corner)
            out[i] = (line[i] + predictor) & 0xFF
        rows[r] = out
    return rows.reshape(height, width, channels).astype(np.uint8)


def test_cli_fov_is_the_vertical_field_of_view(gl, tmp_path):
    """``extrutool preview --fov 40`` on a 160x90 image: the markers land where a 40 degree
    *vertical* field of view puts them (a horizontal one would put RED at row 45 - 33.75 / 1.78)."""
    size = (160, 90)
    markers, expected = _framing_markers(size)
    asset = write_scene(PbrScene(tuple(markers)), tmp_path / "markers.glb")
    image_path = tmp_path / "view.png"
    command = [sys.executable, "-m", "extrutool", "preview", str(asset), "-o", str(image_path), "--size", "160x90"]
    command += ["--eye", f"0,0,{DISTANCE:g}", "--target", "0,0,0", "--up", "0,1,0", "--fov", f"{FOV_DEG:g}"]
    result = subprocess.run(command, capture_output=True, text=True, check=False, timeout=120)
    assert result.returncode == 0, result.stderr
    image = _decode_png(image_path)
    assert image.shape[:2] == (90, 160) and image.shape[2] == 4
    for color, position in expected.items():
        _assert_at(image, color, position)


@pytest.mark.parametrize("size", SIZES, ids=["160x90", "90x160"])
def test_the_oracles_camera_follows_the_same_arithmetic(size):
    """tests/camera_math.py, which the ground-truth tests use, puts points where the hand
    arithmetic above does (pixel units, row 0 at the top), a rolled camera included."""
    width, height = size
    half_width = HALF_HEIGHT * width / height
    points = np.array([[0.0, 0.75 * HALF_HEIGHT, 0.0], [0.75 * half_width, 0.0, 0.0], [-half_width, HALF_HEIGHT, 0.0]])
    found = pixel_positions(points, _front_camera(), size)
    np.testing.assert_allclose(found, [[width / 2, height / 8], [7 * width / 8, height / 2], [0.0, 0.0]], atol=1e-9)
    a = math.radians(30.0)
    rolled = pixel_positions(np.array([[0.0, 1.0, 0.0]]), _front_camera((math.sin(a), math.cos(a), 0.0)), size)[0]
    hand = ((-math.sin(a) / half_width + 1) / 2 * width, (1 - math.cos(a) / HALF_HEIGHT) / 2 * height)
    np.testing.assert_allclose(rolled, hand, atol=1e-9)
    # The rays the CPU references cast go through the pixel centres, c + 0.5 and r + 0.5.
    eye, directions = pixel_rays(_front_camera((math.sin(a), math.cos(a), 0.0)), size)
    through = pixel_positions((eye + directions).reshape(-1, 3), _front_camera((math.sin(a), math.cos(a), 0.0)), size)
    rows, columns = np.mgrid[0:height, 0:width]
    np.testing.assert_allclose(through, np.stack([columns.ravel() + 0.5, rows.ravel() + 0.5], axis=1), atol=1e-9)
