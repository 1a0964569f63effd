"""Bake: a shape image in, an extrusion map out (the paper's section 3).

Three distance methods (:mod:`extrutool.baking.distance`): ``exact`` (default for binary input),
``4sed`` (the paper's Danielsson transform, for comparison) and ``subpixel`` (default when the
input has anti-aliased grey edges). The gradient comes from the *signed* field (outside distance
minus inside distance), so it is a unit vector just inside the outline too, where a renderer
reads it after refining a hit onto the wall.

OpenCV and the compiled kernels (numba, :mod:`extrutool.baking.kernels` and
:mod:`extrutool.baking.distance`) are imported by the functions that run them: commands read the
defaults below, and ``shape_mask`` is plain numpy, without paying for numba (0.4 s here) and OpenCV.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np

from extrutool.baking.extrusion_map import DISTANCE_METHODS as METHODS
from extrutool.baking.extrusion_map import ExtrusionMap
from extrutool.core.errors import ExtrutoolWarning, InputError, UsageError
from extrutool.core.images import Image, read_image

#: Texels above this luminance (or alpha) are shape.
DEFAULT_THRESHOLD = 0.5
#: Distances are clamped to this many texels before normalisation; at 8 bits one level is
#: 64/255 = 0.25 texel, fine enough for safe marching while still leaping far.
DEFAULT_MAX_DISTANCE = 64.0

#: Standard deviation (texels) of the Gaussian applied to the signed field before its gradient,
#: by method: the sigma whose worst 99th-percentile angular error against analytic normals,
#: within 2 texels of the outline, is smallest over disks and squares at 8 and 27 degrees
#: (``extrutool bench bake`` reruns the sweep). Pixel-centre distances follow the texel
#: staircase: plain differences err 9-10 degrees on average there, sigma 1.5 brings that to
#: 1-3.6 (99th percentile under 10). Sub-pixel distances are smooth already: sigma 0.75 gives
#: 0.2-0.6 degrees mean, 2 at the 99th.
GRADIENT_SIGMA = {"exact": 1.5, "4sed": 1.5, "subpixel": 0.75}

#: Input counts as anti-aliased (and gets the sub-pixel method by default) when, along at least
#: this share of its outline, a grey texel sits between near-black and near-white neighbours.
GREY_EDGE_SHARE = 0.25
#: Levels within this of black or white count as black or white when judging edges (noise, JPEG).
GREY_TOLERANCE = 0.1

_REC709 = np.array([0.2126, 0.7152, 0.0722], np.float32)


def shape_coverage(pixels: np.ndarray) -> np.ndarray:
    """Grey-level coverage of the shape in [0, 1]: alpha when it varies, else luminance."""
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    channels = pixels.shape[2]
    if channels in (2, 4):
        alpha = pixels[..., channels - 1]
        if float(alpha.min()) != float(alpha.max()):
            return np.clip(alpha, 0.0, 1.0).astype(np.float32)
    luminance = pixels[..., :3] @ _REC709 if channels >= 3 else pixels[..., 0]
    return np.clip(luminance, 0.0, 1.0).astype(np.float32)


def shape_mask(pixels: np.ndarray, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """The binary shape of an image: alpha when it varies, else luminance, above ``threshold``.

    ``pixels`` is H x W or H x W x C (C = 1..4), floats in [0, 1]. White (or opaque) is shape.
    """
    return shape_coverage(pixels) > threshold


def _coverage_of(shape: np.ndarray | Image | str | os.PathLike[str]) -> tuple[np.ndarray, str | None]:
    """Grey-level coverage (float32), or the boolean mask itself when given one."""
    if isinstance(shape, (str, os.PathLike)):
        return shape_coverage(read_image(shape).pixels), str(Path(shape))
    if isinstance(shape, Image):
        return shape_coverage(shape.pixels), None
    array = np.asarray(shape)
    if array.dtype == bool and array.ndim == 2:
        return array, None
    return shape_coverage(array.astype(np.float32)), None


def outline_band(mask: np.ndarray) -> np.ndarray:
    """Texels within one texel (3 x 3) of the outline, on either side."""
    import cv2

    as_u8 = np.ascontiguousarray(mask).view(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    return cv2.dilate(as_u8, kernel) != cv2.erode(as_u8, kernel)


def has_grey_edges(coverage: np.ndarray, mask: np.ndarray) -> bool:
    """Whether the outline is anti-aliased: along at least GREY_EDGE_SHARE of it, a grey texel
    sits between near-black and near-white neighbours (so a grey or noisy *background* does not
    count, only grey *edges*)."""
    import cv2

    band = outline_band(mask)
    if not band.any():
        return False
    kernel = np.ones((3, 3), np.uint8)
    low = cv2.dilate((coverage <= GREY_TOLERANCE).view(np.uint8), kernel).astype(bool)
    high = cv2.dilate((coverage >= 1.0 - GREY_TOLERANCE).view(np.uint8), kernel).astype(bool)
    grey = (coverage > GREY_TOLERANCE) & (coverage < 1.0 - GREY_TOLERANCE)
    edges = np.count_nonzero(grey & band & low & high)
    return edges >= GREY_EDGE_SHARE * (np.count_nonzero(band) / 2.0)


def _coverage_about_half(coverage: np.ndarray, threshold: float) -> np.ndarray:
    """Remap grey levels so that ``threshold`` becomes 0.5, where the sub-pixel outline lies."""
    if threshold == 0.5:
        return coverage
    below = coverage / (2.0 * threshold) if threshold > 0 else np.zeros_like(coverage)
    above = 0.5 + (coverage - threshold) / (2.0 * (1.0 - threshold))
    return np.where(coverage <= threshold, below, above).astype(np.float32)


def unit_gradient(signed: np.ndarray, sigma: float, *, periodic: bool = False) -> np.ndarray:
    """Unit gradient (H x W x 2: d/du, d/dv) of a signed field, after a Gaussian of ``sigma``.

    Central differences; where they vanish (a ridge one texel wide, such as a hair-thin line's
    own texels) Scharr's wider stencil decides, and where even that is flat (no wall anywhere
    near, so no renderer reads it) the vector is (1, 0).
    """
    import cv2

    from extrutool.baking import kernels

    field = np.ascontiguousarray(signed, np.float32)
    # Blur a copy grown past the edges (wrapped, or continued linearly): OpenCV's own borders
    # cannot wrap, and replicating flattens the slope at the image's edge. The differences then
    # read the grown copy, one texel past the edge included.
    reach = math.ceil(4 * sigma) + 1 if sigma > 0 else 1
    grown = kernels.padded(field, reach, periodic)
    if sigma > 0:
        grown = cv2.GaussianBlur(grown, (0, 0), sigma)
    return kernels.unit_gradient(grown, field, periodic, reach)


def signed_field(
    outside: np.ndarray, inside: np.ndarray, mask: np.ndarray, method: str, clamp: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (negative inside, continuous across the outline) and the outside distance
    clamped to ``clamp``, computed in one pass.

    Pixel-centre methods put the outline half a texel from either side's centres
    (``d_out - 1/2`` outside, ``-(d_in - 1/2)`` inside); sub-pixel distances are measured to
    the outline already.
    """
    from extrutool.baking import kernels

    return kernels.signed_field(outside, inside, mask, 0.0 if method == "subpixel" else 0.5, float(clamp))


def choose_method(method: str, coverage: np.ndarray, mask: np.ndarray) -> str:
    """Resolve ``"auto"``: sub-pixel for anti-aliased input, exact otherwise."""
    if method == "auto":
        return "subpixel" if has_grey_edges(coverage, mask) else "exact"
    if method not in METHODS:
        raise UsageError(f"unknown distance method {method!r}; choose auto or one of {', '.join(METHODS)}")
    return method


def bake(
    shape: np.ndarray | Image | str | os.PathLike[str],
    *,
    threshold: float = DEFAULT_THRESHOLD,
    max_distance: float = DEFAULT_MAX_DISTANCE,
    method: str = "auto",
    tileable: bool = False,
    invert: bool = False,
) -> ExtrusionMap:
    """Bake an extrusion map from a shape: an image path, an :class:`Image` or an array.

    Arrays may be boolean masks (used as they are) or grey/colour images in [0, 1].
    ``method`` is ``"auto"`` (sub-pixel for anti-aliased input, else exact), ``"exact"``,
    ``"4sed"`` or ``"subpixel"``; ``tileable`` makes distances periodic across the map's edges.
    ``invert`` bakes the complement of the thresholded shape (what is *not* above the
    threshold is shape; grey outlines stay where they were), so a material with a floor shows
    the input's shapes cut into the surface instead of standing on it; the map's metadata says so
    (``extrutool:inverted``).
    An empty shape (after inverting) is an error; a shape that fills the whole map gives a valid
    map (the top face everywhere) and an :class:`ExtrutoolWarning`.
    """
    from extrutool.baking.distance import distances

    if not 0.0 <= threshold < 1.0:
        raise UsageError(f"threshold must be in [0, 1), got {threshold}")
    if not (np.isfinite(max_distance) and max_distance > 0):
        raise UsageError(f"max distance must be a positive number of texels, got {max_distance}")
    coverage, origin = _coverage_of(shape)
    if coverage.ndim != 2 or coverage.size == 0:
        raise InputError("shape image has no pixels", origin)
    binary = coverage.dtype == bool
    mask = coverage if binary else coverage > threshold
    if invert:
        mask = ~mask
    if not mask.any():
        if invert:
            raise InputError(f"inverted shape is empty: every pixel is above the threshold {threshold}", origin)
        raise InputError(f"shape is empty: no pixel is above the threshold {threshold}", origin)
    # Whether edges are grey does not depend on which side is shape (the test is symmetric).
    chosen = choose_method("exact" if binary and method == "auto" else method, coverage, mask)
    if mask.all():
        what = "no pixel is above the threshold, so inverted every pixel is shape" if invert else "every pixel is shape"
        warnings.warn(
            f"{origin or 'shape'}: {what}; the map renders as a flat top face",
            ExtrutoolWarning,
            stacklevel=2,
        )
        flat = np.zeros((*mask.shape, 2), np.float32)
        flat[..., 0] = 1.0
        return ExtrusionMap(
            mask, np.zeros(mask.shape, np.float32), flat, float(max_distance), tileable, chosen, inverted=invert
        )
    if chosen != "subpixel":
        grey = mask  # only the sub-pixel method reads grey levels
    elif binary:
        grey = mask.astype(np.float32)
    else:
        # Grey levels place the outline only next to it: elsewhere (a grey or noisy background,
        # JPEG ringing) they would seed phantom edges, so away from the outline the mask decides.
        about_half = _coverage_about_half(coverage, threshold)
        if invert:  # the same outline, the other side of it covered
            about_half = 1.0 - about_half
        grey = np.where(outline_band(mask), about_half, mask).astype(np.float32)
    measured = distances(grey, mask, chosen, tileable=tileable, max_distance=max_distance)
    # Every method gives 0 on shape texels already (sub-pixel ones are clamped at the outline).
    signed, outside = signed_field(measured.outside, measured.inside, mask, chosen, max_distance)
    return ExtrusionMap(
        shape=mask,
        distance=outside,
        gradient=unit_gradient(signed, GRADIENT_SIGMA[chosen], periodic=tileable),
        max_distance=float(max_distance),
        tileable=tileable,
        distance_method=chosen,
        inverted=invert,
    )
