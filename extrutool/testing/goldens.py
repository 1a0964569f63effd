"""Golden renders: compare a render with a reference PNG, perceptually, with named tolerances.

The metric is NVIDIA's FLIP (``flip-evaluator``) on the colour, composited over black, plus the
coverage (alpha) the renders report. Two figures decide: the mean FLIP error over the image, and
the share of pixels that are *visibly* different (FLIP error above :data:`VISIBLE_FLIP`, or the
surface present in one render and not the other). ``extrutool bench goldens`` measures why:
another software rasteriser's render of the same scene (Mesa's softpipe against llvmpipe) stays
far below the default tolerance, while a one-degree camera change or a 2% deeper extrusion lands
far above it (docs/bench-goldens.md).

No pytest here: :mod:`extrutool.testing.pytest_plugin` is the thin layer over it.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from extrutool.core.errors import ExtrutoolError, InputError, UsageError
from extrutool.core.images import read_image, write_image

#: A pixel whose FLIP error is above this is visibly different (FLIP's errors run from 0 to 1;
#: rasteriser noise measured here stays below 0.02 per pixel).
VISIBLE_FLIP = 0.1


@dataclass(frozen=True)
class Tolerance:
    """How far a render may drift from its golden and still pass."""

    max_mean_flip: float
    max_visible_fraction: float  # of all pixels

    def describe(self) -> str:
        return f"mean FLIP <= {self.max_mean_flip:g}, visibly different pixels <= {self.max_visible_fraction:.3%}"


#: Named tolerances. ``exact``: pixel for pixel. ``default``: what the same renderer on another
#: machine, or another software rasteriser, may change (measured: softpipe against llvmpipe on
#: every golden scene). ``loose``: allowances for drivers that were not measured here (GPUs);
#: it still catches a one-degree turn, but lets most 2% depth changes through.
TOLERANCES: dict[str, Tolerance] = {
    "exact": Tolerance(0.0, 0.0),
    "default": Tolerance(1e-3, 2e-4),
    "loose": Tolerance(1e-2, 5e-3),
}


@dataclass(frozen=True)
class Comparison:
    """One render against its golden."""

    mean_flip: float
    visible_fraction: float
    identical: bool

    def passes(self, tolerance: Tolerance) -> bool:
        if tolerance.max_mean_flip == 0.0 and tolerance.max_visible_fraction == 0.0:
            return self.identical
        return self.mean_flip <= tolerance.max_mean_flip and self.visible_fraction <= tolerance.max_visible_fraction

    def describe(self) -> str:
        return f"mean FLIP {self.mean_flip:.5f}, {self.visible_fraction:.3%} of pixels visibly different"


def tolerance_named(tolerance: str | Tolerance) -> Tolerance:
    if isinstance(tolerance, Tolerance):
        return tolerance
    if tolerance not in TOLERANCES:
        raise UsageError(f"unknown tolerance {tolerance!r}; the named ones are {', '.join(TOLERANCES)}")
    return TOLERANCES[tolerance]


def _flip():
    try:
        import flip_evaluator
    except ImportError:
        raise ExtrutoolError("comparing renders needs NVIDIA FLIP: pip install 'extrutool[pytest]'") from None
    return flip_evaluator


def _over_black(image: np.ndarray) -> np.ndarray:
    rgb = image[..., :3].astype(np.float32) / 255.0
    return np.ascontiguousarray(rgb * (image[..., 3:4].astype(np.float32) / 255.0))


def compare(expected: np.ndarray, actual: np.ndarray) -> Comparison:
    """Compare two H x W x 4 uint8 renders of one size (alpha 0 where nothing was hit)."""
    if expected.shape != actual.shape:
        raise UsageError(
            f"renders differ in size: expected {expected.shape[1]}x{expected.shape[0]}, "
            f"got {actual.shape[1]}x{actual.shape[0]}"
        )
    if np.array_equal(expected, actual):
        return Comparison(0.0, 0.0, True)
    error, mean, _ = _flip().evaluate(_over_black(expected), _over_black(actual), "LDR", applyMagma=False)
    error = np.asarray(error).reshape(expected.shape[:2])
    coverage_changed = (expected[..., 3] >= 128) != (actual[..., 3] >= 128)
    visible = (error > VISIBLE_FLIP) | coverage_changed
    return Comparison(float(mean), float(visible.mean()), False)


def difference_image(expected: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """FLIP's error map in its magma colours (black: no difference), opaque RGBA uint8."""
    magma, _, _ = _flip().evaluate(_over_black(expected), _over_black(actual), "LDR")
    rgb = np.clip(np.asarray(magma) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return np.concatenate([rgb, np.full((*rgb.shape[:2], 1), 255, np.uint8)], axis=-1)


def read_golden(path: str | os.PathLike[str]) -> np.ndarray:
    """A golden PNG as H x W x 4 uint8."""
    image = read_image(path)
    pixels = image.pixels
    if pixels.ndim != 3 or pixels.shape[2] != 4:
        raise InputError("a golden render must be an RGBA image", path)
    return np.clip(pixels * 255.0 + 0.5, 0, 255).astype(np.uint8)


def write_golden(pixels: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write a render as a golden PNG (atomically); the same pixels give the same bytes."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_image(pixels, path)


def side_by_side(images: Sequence[np.ndarray]) -> np.ndarray:
    """Renders next to each other, left to right, on an opaque grey background (so that what
    a render does not cover shows), with a 4-pixel gap."""
    gap = 4
    height = max(image.shape[0] for image in images)
    width = sum(image.shape[1] for image in images) + gap * (len(images) - 1)
    sheet = np.full((height, width, 4), (96, 96, 96, 255), np.uint8)
    x = 0
    for image in images:
        alpha = image[..., 3:4].astype(np.float32) / 255.0
        region = sheet[: image.shape[0], x : x + image.shape[1], :3].astype(np.float32)
        sheet[: image.shape[0], x : x + image.shape[1], :3] = (image[..., :3] * alpha + region * (1 - alpha)).astype(
            np.uint8
        )
        x += image.shape[1] + gap
    return sheet


@dataclass(frozen=True)
class Mismatch:
    """A failed comparison and the images it left for a person to look at."""

    view: str
    golden: Path
    comparison: Comparison | None  # None: the render and the golden differ in size
    images: tuple[Path, ...]  # actual, expected, then (same size) difference and all three side by side
    detail: str = ""  # what differs, for a size mismatch

    def describe(self) -> str:
        return self.detail if self.comparison is None else self.comparison.describe()


def write_mismatch(
    view: str, golden: Path, expected: np.ndarray, actual: np.ndarray, comparison: Comparison | None, folder: Path
) -> Mismatch:
    """Write actual, expected and difference images, and the three side by side, to ``folder``
    as ``<file stem>-actual.png``...; the stem is ``view`` with anything but letters, digits,
    '.', '_' and '-' replaced, so a view's name cannot leave the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = safe_name(view)
    images = [write_image(actual, folder / f"{stem}-actual.png")]
    images.append(write_image(expected, folder / f"{stem}-expected.png"))
    detail = ""
    if comparison is None:
        detail = (
            f"the render is {actual.shape[1]}x{actual.shape[0]}, the golden {expected.shape[1]}x{expected.shape[0]}"
        )
    else:
        difference = difference_image(expected, actual)
        images.append(write_image(difference, folder / f"{stem}-diff.png"))
        images.append(write_image(side_by_side([expected, actual, difference]), folder / f"{stem}-compare.png"))
    return Mismatch(view, golden, comparison, tuple(images), detail)


def safe_name(name: str) -> str:
    """``name`` as one path component: runs of other characters become '-'."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.") or "view"


def check_renders(
    renders: Mapping[str, np.ndarray],
    goldens: Mapping[str, Path],
    tolerance: Tolerance,
    failures: Path,
) -> tuple[list[str], list[Mismatch]]:
    """Compare each view's render with its golden. Returns (views without a golden, mismatches)."""
    missing, mismatches = [], []
    for view, actual in renders.items():
        path = goldens[view]
        if not path.exists():
            missing.append(view)
            continue
        expected = read_golden(path)
        if expected.shape != actual.shape:
            mismatches.append(write_mismatch(view, path, expected, actual, None, failures))
            continue
        comparison = compare(expected, actual)
        if not comparison.passes(tolerance):
            mismatches.append(write_mismatch(view, path, expected, actual, comparison, failures))
    return missing, mismatches


def require_flip() -> None:
    """Raise the install hint now, not at the first mismatch, when FLIP is missing."""
    _flip()
