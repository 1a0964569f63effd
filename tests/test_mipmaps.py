"""Minification: a material texture seen with many texels to a pixel comes out as its texels'
average in linear light, evenly over the surface, which only mipmaps give (docs/rendering.md,
"Shading: glTF materials": mipmaps generated, LINEAR_MIPMAP_LINEAR, textures sRGB-decoded
before filtering).

The ground truth is the texture's own arithmetic, not a render: a checker of one-texel red and
blue cells averages, over any even block of texels, to half red and half blue in linear light;
every mip level from 1 up is exactly that colour, so wherever a pixel's footprint spans two
texels or more (level of detail 1 or more) the unlit pixel is that average sRGB-encoded. The
same plane sampled without mipmaps (minFilter LINEAR) reads one bilinear sample per pixel and
aliases between red and blue, which shows the check measures mipmapping; and averaging the
encoded values instead (a mip chain built in sRGB space) would give a colour some 60 levels
darker, which shows it measures the chain's colour space too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import binary_erosion

import extrutool
from extrutool.core.camera import Camera
from extrutool.gltf.constants import LINEAR, LINEAR_MIPMAP_LINEAR

from .brdf_reference import Material, PbrScene, Texture, TextureSlot, srgb_decode, srgb_encode
from .pbr_assets import quad, write_scene

CHECKER_SIZE = 256  # texels per side, one cell each
RED, BLUE = (255, 0, 0), (0, 0, 255)  # sRGB
SCREEN = (96, 96)
PLANE_SIZE = 2.0  # metres per side
#: Eyes far enough from the plane that every pixel spans two texels or more along u (checked).
CAMERAS = {
    "facing": Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0)),
    "grazing": Camera(eye=(0.0, -4.2, 1.6), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)),
}
INTERIOR_MARGIN = 2  # pixels left out along the plane's outline


def _checker() -> np.ndarray:
    rows, columns = np.mgrid[0:CHECKER_SIZE, 0:CHECKER_SIZE]
    red = (rows + columns) % 2 == 0
    pixels = np.full((CHECKER_SIZE, CHECKER_SIZE, 4), 255, np.uint8)
    pixels[..., :3] = np.where(red[..., None], RED, BLUE)
    return pixels


def _linear_light_mean() -> np.ndarray:
    """The red and blue cells' mean in linear light, sRGB-encoded, in 8-bit levels."""
    return srgb_encode(srgb_decode(np.array([RED, BLUE]) / 255.0).mean(axis=0)) * 255.0


def _encoded_mean() -> np.ndarray:
    """The mean of the encoded values: what a mip chain averaged in sRGB space would hold."""
    return np.array([RED, BLUE], np.float64).mean(axis=0)


def _plane(path: Path, min_filter: int) -> Path:
    checker = Texture(_checker(), mag_filter=LINEAR, min_filter=min_filter)
    material = Material(unlit=True, base_color_texture=TextureSlot(checker))
    plane = quad(material, u_axis=(PLANE_SIZE, 0.0, 0.0), up_axis=(0.0, PLANE_SIZE, 0.0), cells=1)
    return write_scene(PbrScene((plane,)), path)


def _interior_colours(path: Path, camera: Camera) -> np.ndarray:
    """The RGB levels of the plane's pixels away from its outline, after checking that each
    spans two texels or more along u (level of detail 1 or more: the mips that are uniform)."""
    image = extrutool.preview(path, camera=camera, size=SCREEN)
    covered = image[..., 3] > 0
    # u runs along the screen's rows, over the plane's whole width, so its widest row is where a
    # pixel spans the fewest texels.
    widest_row = int(covered.sum(axis=1).max())
    assert CHECKER_SIZE / widest_row >= 2.0, f"the plane is {widest_row} pixels wide: too near to minify"
    interior = binary_erosion(covered, iterations=INTERIOR_MARGIN)
    assert interior.sum() > 400
    return image[interior][:, :3].astype(np.float64)


@pytest.fixture(scope="module")
def planes(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("mipmaps")
    return {
        "mipmapped": _plane(folder / "checker-mipmapped.glb", LINEAR_MIPMAP_LINEAR),
        "no mipmaps": _plane(folder / "checker-linear.glb", LINEAR),
    }


def test_the_two_means_are_far_apart():
    # The checks below tell the two colour spaces apart only because these differ by far more
    # than their tolerance.
    linear, encoded = _linear_light_mean(), _encoded_mean()
    assert np.allclose(linear[[0, 2]], 187.5, atol=0.5) and linear[1] == 0.0
    assert np.all(linear[[0, 2]] - encoded[[0, 2]] > 50)


@pytest.mark.parametrize("view", sorted(CAMERAS))
def test_a_minified_checker_is_its_linear_light_average_everywhere(gl, planes, view):
    colours = _interior_colours(planes["mipmapped"], CAMERAS[view])
    linear, encoded = _linear_light_mean(), _encoded_mean()
    mean = colours.mean(axis=0)
    assert np.all(np.abs(mean - linear) <= 3.0), f"mean {mean.round(2)}, linear-light average {linear.round(2)}"
    red_and_blue = [0, 2]  # green is 0 in both cells and both means
    nearer_linear = np.abs(mean - linear)[red_and_blue] < np.abs(mean - encoded)[red_and_blue] - 40
    assert nearer_linear.all(), f"mean {mean.round(2)}: the mips were averaged in sRGB space ({encoded})"
    # Evenly: no pixel shows a cell's own colour, nor a moiré.
    assert colours.std(axis=0).max() <= 1.5
    assert np.abs(colours - linear).max() <= 4.0
    assert np.abs(colours[:, 0] - colours[:, 2]).max() <= 4.0  # as red as it is blue


@pytest.mark.parametrize("view", sorted(CAMERAS))
def test_without_mipmaps_the_same_plane_aliases(gl, planes, view):
    # One bilinear sample per pixel: it lands anywhere between a red and a blue texel's centre,
    # so pixels scatter from near-pure red to near-pure blue.
    colours = _interior_colours(planes["no mipmaps"], CAMERAS[view])
    assert colours.std(axis=0)[[0, 2]].min() > 15.0
    red_minus_blue = colours[:, 0] - colours[:, 2]
    assert np.abs(red_minus_blue).mean() > 25.0
    assert red_minus_blue.max() > 150.0 and red_minus_blue.min() < -150.0
