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

import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from extrutool.core.camera import Camera
from extrutool.core.errors import ExtrutoolError, InputError, UsageError
from extrutool.core.images import read_image, write_image

#: A pixel whose FLIP error is above this is visibly different (FLIP's errors run from 0 to 1;
#: rasteriser noise measured here stays below 0.02 per pixel).
VISIBLE_FLIP = 0.1
#: A pixel counts as covered by the surface from this alpha on (renders are 0 where nothing was hit).
COVERED_ALPHA = 128
#: A golden must show something: at least this share of its pixels covered. A camera that looks
#: past the asset, or an asset that lost its surface, gives a render below it, which would
#: otherwise pass against an equally blank golden forever.
MIN_COVERAGE = 0.005
#: The PNG text chunk (tEXt) a golden keeps its camera in, as JSON.
CAMERA_KEY = "extrutool:camera"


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
    coverage_changed = (expected[..., 3] >= COVERED_ALPHA) != (actual[..., 3] >= COVERED_ALPHA)
    visible = (error > VISIBLE_FLIP) | coverage_changed
    return Comparison(float(mean), float(visible.mean()), False)


def difference_image(expected: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """FLIP's error map in its magma colours (black: no difference), opaque RGBA uint8."""
    magma, _, _ = _flip().evaluate(_over_black(expected), _over_black(actual), "LDR")
    rgb = np.clip(np.asarray(magma) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return np.concatenate([rgb, np.full((*rgb.shape[:2], 1), 255, np.uint8)], axis=-1)


def coverage(pixels: np.ndarray) -> float:
    """The share of a render's pixels the surface covers (H x W x 4 uint8)."""
    return float((pixels[..., 3] >= COVERED_ALPHA).mean())


@dataclass(frozen=True)
class CameraRecord:
    """The camera a golden was rendered with, and the render's size (width, height)."""

    camera: Camera
    size: tuple[int, int]

    def as_json(self) -> str:
        """Sorted keys and Python's shortest float repr: the same camera gives the same bytes,
        and reading it back gives the very same floats."""
        camera = self.camera
        record = {
            "eye": list(camera.eye),
            "target": list(camera.target),
            "up": list(camera.up),
            "fov": camera.fov_deg,
            "near": camera.near,
            "far": camera.far,
            "size": list(self.size),
        }
        return json.dumps(record, sort_keys=True, allow_nan=False)

    @classmethod
    def from_json(cls, text: str, origin: str | os.PathLike[str]) -> CameraRecord:
        problem = f"its {CAMERA_KEY} text is not a camera record"
        try:
            data = json.loads(text)
            eye, target, up = (tuple(float(v) for v in data[key]) for key in ("eye", "target", "up"))
            width, height = (int(v) for v in data["size"])
            near, far = (None if data.get(key) is None else float(data[key]) for key in ("near", "far"))
            if len(eye) != 3 or len(target) != 3 or len(up) != 3 or width <= 0 or height <= 0:
                raise ValueError(problem)
            camera = Camera(eye, target, up, float(data["fov"]), near=near, far=far)
        except (ValueError, TypeError, KeyError, OverflowError, UsageError) as error:
            detail = error.message if isinstance(error, UsageError) else None
            raise InputError(f"golden render: {problem}{f' ({detail})' if detail else ''}", origin) from None
        planes = [plane for plane in (near, far) if plane is not None]
        if not all(0.0 < plane < math.inf for plane in planes) or (len(planes) == 2 and near >= far):
            raise InputError(f"golden render: {problem} (near and far must be 0 < near < far)", origin)
        return cls(camera, (width, height))


@dataclass(frozen=True)
class Golden:
    """A golden render as read back: its pixels and the camera it records (None in goldens
    written before goldens recorded their camera)."""

    pixels: np.ndarray
    record: CameraRecord | None


def read_golden_file(path: str | os.PathLike[str]) -> Golden:
    """A golden PNG: H x W x 4 uint8 pixels and its camera record, if it has one."""
    image = read_image(path)
    pixels = image.pixels
    if pixels.ndim != 3 or pixels.shape[2] != 4:
        raise InputError("a golden render must be an RGBA image", path)
    text = image.metadata.get(CAMERA_KEY)
    record = None if text is None else CameraRecord.from_json(text, path)
    return Golden(np.clip(pixels * 255.0 + 0.5, 0, 255).astype(np.uint8), record)


def read_golden(path: str | os.PathLike[str]) -> np.ndarray:
    """A golden PNG as H x W x 4 uint8."""
    return read_golden_file(path).pixels


def write_golden(pixels: np.ndarray, path: str | os.PathLike[str], record: CameraRecord | None = None) -> Path:
    """Write a render as a golden PNG (atomically), with the camera it was rendered with in a
    text chunk; the same pixels and camera give the same bytes."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_image(pixels, path, {CAMERA_KEY: record.as_json()} if record else None)


@dataclass(frozen=True)
class Change:
    """What replacing a golden's pixels with a render changes, as ``update`` reports it."""

    changed_fraction: float  # pixels with any channel different
    max_difference: int  # largest change of one channel, in 8-bit levels
    old_coverage: float
    new_coverage: float
    comparison: Comparison | None  # None: the sizes differ

    def describe(self) -> str:
        if self.comparison is None:
            return f"size changed, coverage {self.old_coverage:.1%} -> {self.new_coverage:.1%}"
        return (
            f"{self.changed_fraction:.2%} of pixels changed, max difference {self.max_difference}/255, "
            f"{self.comparison.describe()}, coverage {self.old_coverage:.1%} -> {self.new_coverage:.1%}"
        )


def change(expected: np.ndarray, actual: np.ndarray) -> Change:
    """The figures of replacing ``expected`` by ``actual`` (H x W x 4 uint8 each)."""
    old, new = coverage(expected), coverage(actual)
    if expected.shape != actual.shape:
        return Change(1.0, 255, old, new, None)
    difference = np.abs(expected.astype(np.int16) - actual.astype(np.int16))
    changed = float(difference.any(axis=-1).mean())
    return Change(changed, int(difference.max()), old, new, compare(expected, actual))


#: A 5 x 7 bitmap font of the letters the comparison sheet's labels use (no font library is a
#: dependency, and a drawn label must be the same bytes on every machine).
_GLYPHS: dict[str, tuple[str, ...]] = {
    "a": (".....", ".....", ".###.", "....#", ".####", "#...#", ".####"),
    "c": (".....", ".....", ".###.", "#....", "#....", "#...#", ".###."),
    "d": ("....#", "....#", ".##.#", "#..##", "#...#", "#...#", ".####"),
    "e": (".....", ".....", ".###.", "#...#", "#####", "#....", ".###."),
    "f": ("..##.", ".#..#", ".#...", "###..", ".#...", ".#...", ".#..."),
    "g": (".....", ".####", "#...#", "#...#", ".####", "....#", ".###."),
    "i": ("..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###."),
    "l": (".##..", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."),
    "n": (".....", ".....", "#.##.", "##..#", "#...#", "#...#", "#...#"),
    "o": (".....", ".....", ".###.", "#...#", "#...#", "#...#", ".###."),
    "r": (".....", ".....", "#.##.", "##..#", "#....", "#....", "#...."),
    "t": (".#...", ".#...", "###..", ".#...", ".#...", ".#..#", "..##."),
    "u": (".....", ".....", "#...#", "#...#", "#...#", "#..##", ".##.#"),
    " ": (".....",) * 7,
}
GLYPH_WIDTH, GLYPH_HEIGHT = 5, 7
PANEL_LABELS = ("golden", "actual", "difference")


def text_mask(text: str, scale: int = 1) -> np.ndarray:
    """``text`` drawn with the built-in font: a boolean mask, one blank column between letters,
    each font pixel ``scale`` x ``scale``."""
    unknown = sorted(set(text) - _GLYPHS.keys())
    if unknown:
        raise ValueError(f"the label font has no {' '.join(unknown)!r}")
    cells = [np.array([[c == "#" for c in row] for row in _GLYPHS[letter]]) for letter in text]
    blank = np.zeros((GLYPH_HEIGHT, 1), bool)
    mask = np.concatenate([part for cell in cells for part in (cell, blank)][:-1], axis=1)
    return mask.repeat(scale, axis=0).repeat(scale, axis=1)


def side_by_side(images: Sequence[np.ndarray], labels: Sequence[str] | None = None) -> np.ndarray:
    """Renders next to each other, left to right, on an opaque grey background (so that what
    a render does not cover shows), with a 4-pixel gap; ``labels`` are written above them, as
    large as the narrowest render lets every label fit."""
    gap = 4
    labels = list(labels or [])
    narrowest = min(image.shape[1] for image in images)
    longest = max((len(label) for label in labels), default=0)
    scale = max(1, min(3, (narrowest - 2) // max(1, longest * (GLYPH_WIDTH + 1)))) if labels else 0
    strip = (GLYPH_HEIGHT + 4) * scale if labels else 0
    height = max(image.shape[0] for image in images) + strip
    width = sum(image.shape[1] for image in images) + gap * (len(images) - 1)
    sheet = np.full((height, width, 4), (96, 96, 96, 255), np.uint8)
    x = 0
    for number, image in enumerate(images):
        alpha = image[..., 3:4].astype(np.float32) / 255.0
        panel = sheet[strip : strip + image.shape[0], x : x + image.shape[1], :3]
        panel[...] = (image[..., :3] * alpha + panel.astype(np.float32) * (1 - alpha)).astype(np.uint8)
        if number < len(labels):
            mask = text_mask(labels[number], scale)[:, : image.shape[1] - scale]
            top, left = 2 * scale, x + scale
            sheet[top : top + mask.shape[0], left : left + mask.shape[1], :3][mask] = 255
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
        sheet = side_by_side([expected, actual, difference], PANEL_LABELS)
        images.append(write_image(sheet, folder / f"{stem}-compare.png"))
    return Mismatch(view, golden, comparison, tuple(images), detail)


def safe_name(name: str) -> str:
    """``name`` as one path component: runs of other characters become '-'."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.") or "view"


@dataclass(frozen=True)
class Verdicts:
    """What checking renders against their goldens found."""

    missing: list[str]  # views without a golden
    blank: list[tuple[str, float]]  # views whose golden shows nothing, with its coverage
    mismatches: list[Mismatch]


def check_renders(
    renders: Mapping[str, np.ndarray],
    goldens: Mapping[str, Path],
    tolerance: Tolerance,
    failures: Path,
    stored: Mapping[str, Golden | None] | None = None,
    min_coverage: float = MIN_COVERAGE,
) -> Verdicts:
    """Compare each view's render with its golden (``stored``: the goldens already read, None
    where there is none; read from ``goldens`` when not given)."""
    missing, blank, mismatches = [], [], []
    for view, actual in renders.items():
        path = goldens[view]
        golden = stored[view] if stored is not None else (read_golden_file(path) if path.exists() else None)
        if golden is None:
            missing.append(view)
            continue
        expected = golden.pixels
        if coverage(expected) < min_coverage:
            blank.append((view, coverage(expected)))
            continue
        if expected.shape != actual.shape:
            mismatches.append(write_mismatch(view, path, expected, actual, None, failures))
            continue
        comparison = compare(expected, actual)
        if not comparison.passes(tolerance):
            mismatches.append(write_mismatch(view, path, expected, actual, comparison, failures))
    return Verdicts(missing, blank, mismatches)


def require_flip() -> None:
    """Raise the install hint now, not at the first mismatch, when FLIP is missing."""
    _flip()
