"""Golden renders of the paper's figure scenes (depths, the iterations view, outward widths,
techniques) through the project's own pytest plugin, and proof that its default tolerance
passes another rasteriser's render while it catches a one-degree camera turn and a 2% depth
change. The goldens are llvmpipe renders in tests/goldens/ (regenerate with
``python -m pytest tests/test_goldens.py --extrutool-update-goldens``)."""

from __future__ import annotations

import numpy as np
import pytest

from extrutool.bench import goldens_bench
from extrutool.demo.demo import FIGURE_CAMERA, FIGURE_SCENE_NAMES, figure_scenes
from extrutool.testing.goldens import TOLERANCES, compare


@pytest.fixture(scope="module")
def figures():
    return figure_scenes()


@pytest.mark.parametrize("name", FIGURE_SCENE_NAMES)
def test_figure_scene_matches_its_golden(gl, figures, extrutool_golden, name):
    scene = figures[name]
    extrutool_golden.check(scene.asset, {"figure": FIGURE_CAMERA}, **scene.options)


@pytest.fixture(scope="module")
def judged():
    """bench goldens' comparisons at the golden size: every figure scene against its softpipe
    render, its camera turned one degree and its extrusion 2% deeper (tests ask for ``gl`` first)."""
    rows, _ = goldens_bench.measure(goldens_bench.SIZES[0])
    return rows


def test_the_default_tolerance_passes_another_rasterisers_render(gl, judged):
    noise = [r for r in judged if r["perturbation"] == "softpipe"]
    assert {r["scene"] for r in noise} == set(FIGURE_SCENE_NAMES)
    failing = [(r["scene"], r["mean_flip"], r["visible_fraction"]) for r in noise if not r["passes_default"]]
    assert not failing
    # Not because the renders are equal: softpipe's differ from llvmpipe's.
    assert any(r["changed_pixels"] > 0 for r in noise)


@pytest.mark.parametrize("perturbation", ["turned 1 deg", "depth +2%"])
def test_the_default_tolerance_catches_a_degree_and_two_percent_depth(gl, judged, perturbation):
    changed = [r for r in judged if r["perturbation"] == perturbation]
    assert {r["scene"] for r in changed} == set(FIGURE_SCENE_NAMES)
    missed = [(r["scene"], r["mean_flip"], r["visible_fraction"]) for r in changed if r["passes_default"]]
    assert not missed


def test_identical_renders_pass_every_tolerance(gl):
    (image,) = goldens_bench.render_figures((64, 64), names=("depth-0.05",)).values()
    comparison = compare(image, image.copy())
    assert comparison.identical and all(comparison.passes(t) for t in TOLERANCES.values())
    changed = image.copy()
    row, column = np.argwhere(image[..., 3] == 255)[0]  # a pixel the surface covers
    changed[row, column, 0] ^= 1  # one level in one pixel: not exact, still within the default
    comparison = compare(image, changed)
    assert not comparison.passes(TOLERANCES["exact"]) and comparison.passes(TOLERANCES["default"])
