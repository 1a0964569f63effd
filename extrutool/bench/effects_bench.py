"""``extrutool bench effects``: what each renderer effect costs in frame time.

The paper's configuration (a plane filling most of a 1024 x 768 screen, a 512^2 map, a 30-step
budget) is rendered with the bare march (``shaders/bench/bare_march.frag``: the same march, wall
normal and one light written straight, with none of the composed shader's conditional code),
with the program a scene that enables no effect gets, and with each effect turned on by itself.
Frames are timed round-robin (the order shuffled each round, so drift in the machine's speed
spreads over every variant) and summarised by their median; the ratios to the
no-effect program are the figures to read. Effects that must not change the picture (tiling
logic on a 1 x 1 map, non-square scaling of a square map, double-sided seen from the front,
depth writes on a lone plane, statistics) are checked to give the same image, pixel for pixel.
"""

from __future__ import annotations

import json
import os
import platform
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from extrutool.baking.bake import bake
from extrutool.bench import scenes
from extrutool.bench.variants import BARE_MARCH, SURFACE, VariantRenderer
from extrutool.core.camera import Camera
from extrutool.core.fileio import write_bytes_atomic
from extrutool.demo import builtin
from extrutool.extrude.apply import apply, save_asset
from extrutool.gltf.scene import Scene, load_scene
from extrutool.render.context import renderer_name
from extrutool.render.features import DEFAULT_REFINE_STEPS, RenderFeatures
from extrutool.render.options import RenderOptions, default_light
from extrutool.render.renderer import Frame

MAP_SIZE = 512
STEPS = 30  # the paper's budget
DEPTH = 0.08
OUTWARD_TEXELS = 2.0
TARGET_NO_EFFECT_RATIO = 1.05  # a scene that enables no effect, against the bare march


@dataclass(frozen=True)
class Variant:
    """One program to time: a feature key change, frame settings, or another fragment shader."""

    name: str
    what: str
    adjust: Callable[[RenderFeatures], RenderFeatures] | None = None
    settings: Callable[[RenderOptions], RenderOptions] | None = None
    fragment: str = SURFACE
    outward: bool = False  # drawn on the asset with outward extrusion
    same_image: bool = False  # must give the no-effect image exactly


def _force(**flags: bool) -> Callable[[RenderFeatures], RenderFeatures]:
    return lambda features: replace(features, **flags)


def variants(lights: tuple[tuple[float, float, float], ...]) -> list[Variant]:
    # Four distinct lights above the plane (normal +Z): the first turned round the normal by quarters.
    x, y, z = lights[0]
    four = ((x, y, z), (-y, x, z), (-x, -y, z), (y, -x, z))
    return [
        Variant(
            "bare march",
            "march, wall normal, one light, written straight (shaders/bench/bare_march.frag)",
            fragment=BARE_MARCH,
            same_image=True,
        ),
        Variant("no effect", "what a scene that enables no effect compiles: march, wall normal, one light"),
        Variant("tiled", "per-copy step limits (FEATURE_TILED) on a 1 x 1 map", _force(tiled=True), same_image=True),
        Variant(
            "non-square",
            "x and y scaled separately (FEATURE_NON_SQUARE) on a square map",
            _force(non_square=True),
            same_image=True,
        ),
        Variant(
            "double-sided",
            "back faces flip (FEATURE_DOUBLE_SIDED), seen from the front",
            _force(double_sided=True),
            same_image=True,
        ),
        Variant(
            "depth write",
            "gl_FragDepth from the hit (FEATURE_DEPTH_WRITE), depth_greater",
            _force(depth_write=True),
            same_image=True,
        ),
        Variant(
            "stats",
            "second output with iterations (FEATURE_STATS)",
            settings=lambda s: replace(s, stats=True),
            same_image=True,
        ),
        Variant(
            "debug iterations",
            "heat map of iterations instead of shading",
            settings=lambda s: replace(s, debug="iterations"),
        ),
        Variant(
            "shadows, 1 light",
            "a second march per wall pixel towards the light",
            settings=lambda s: replace(s, shadows=True),
        ),
        Variant(
            "shadows, 4 lights",
            "four lights, a shadow march to each",
            settings=lambda s: replace(s, shadows=True, light=four),
        ),
        Variant("4 lights, no shadows", "four lights added up", settings=lambda s: replace(s, light=four)),
        Variant(
            f"outward {OUTWARD_TEXELS:g}, refine 0",
            "outward extrusion (level set), no bisection",
            settings=lambda s: replace(s, refine_steps=0),
            outward=True,
        ),
        Variant(
            f"outward {OUTWARD_TEXELS:g}, refine {DEFAULT_REFINE_STEPS}",
            "outward extrusion, default bisection",
            outward=True,
        ),
        Variant(
            f"outward {OUTWARD_TEXELS:g}, refine 8",
            "outward extrusion, 8 bisection steps",
            settings=lambda s: replace(s, refine_steps=8),
            outward=True,
        ),
    ]


@dataclass
class Timing:
    scene: str
    variant: str
    what: str
    median_ms: float
    low_ms: float  # 25th percentile
    high_ms: float  # 75th percentile
    same_image: bool | None  # None: not expected to match
    covered: int
    ratio_to_no_effect: float  # median over rounds of this frame's time / the no-effect frame's, same round
    ratio_low: float  # 25th and 75th percentiles of those paired ratios
    ratio_high: float


def _scene(shape: str, outward: float, folder: Path) -> Scene:
    mask = scenes.text_mask(MAP_SIZE) if shape == "text" else scenes.shapes_mask(MAP_SIZE)
    asset = apply(builtin.quad(2.0, 2.0), bake(mask), depth=DEPTH, max_steps=STEPS, outward=outward)
    path = folder / f"{shape}-{outward:g}.glb"
    save_asset(asset, path)
    return load_scene(path)


def _camera(screen: tuple[int, int]) -> Camera:
    # 40 degrees off the normal; the plane fills most of the screen, as in the paper's figures.
    return Camera((0.0, -1.45, 1.75), (0.0, -0.05, 0.0), (0.0, 1.0, 0.0), fov_deg=50.0)


def time_scene(shape: str, screen: tuple[int, int], rounds: int, log: Callable[[str], None]) -> list[Timing]:
    camera = _camera(screen)
    base = RenderOptions(size=screen, camera=camera, light=default_light(camera), refine_steps=DEFAULT_REFINE_STEPS)
    chosen = variants(base.light)
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch:
        plain, grown = _scene(shape, 0.0, Path(scratch)), _scene(shape, OUTWARD_TEXELS, Path(scratch))
        with VariantRenderer(plain) as plain_renderer, VariantRenderer(grown) as grown_renderer:

            def draw(variant: Variant) -> Frame:
                renderer = grown_renderer if variant.outward else plain_renderer
                settings = variant.settings(base) if variant.settings else base
                return renderer.render_variant(settings, adjust=variant.adjust, fragment=variant.fragment)

            first = {variant.name: draw(variant) for variant in chosen}  # compiles every program
            reference = first["no effect"].image
            samples: dict[str, list[float]] = {variant.name: [] for variant in chosen}
            order = random.Random(20061213)
            for number in range(rounds):
                for variant in order.sample(chosen, len(chosen)):
                    samples[variant.name].append(draw(variant).frame_ms)
                if number % max(rounds // 4, 1) == 0:
                    log(f"bench effects: {shape} {screen[0]}x{screen[1]}: round {number + 1} of {rounds}")
    timings = []
    for variant in chosen:
        times = samples[variant.name]
        quartiles = statistics.quantiles(times, n=4) if rounds > 1 else [times[0]] * 3
        image = first[variant.name].image
        paired = [mine / plain for mine, plain in zip(times, samples["no effect"], strict=True)]
        timings.append(
            Timing(
                shape,
                variant.name,
                variant.what,
                statistics.median(times),
                quartiles[0],
                quartiles[2],
                bool(np.array_equal(image, reference)) if variant.same_image else None,
                int(np.count_nonzero(image[..., 3])),
                statistics.median(paired),
                *(statistics.quantiles(paired, n=4)[::2] if rounds > 1 else (paired[0], paired[0])),
            )
        )
    return timings


def mean_iterations(shape: str, screen: tuple[int, int]) -> float:
    """Mean view-march iterations per covered pixel of the no-effect frame."""
    camera = _camera(screen)
    with (
        tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch,
        VariantRenderer(_scene(shape, 0.0, Path(scratch))) as renderer,
    ):
        frame = renderer.render(RenderOptions(size=screen, camera=camera, stats=True))
    covered = frame.image[..., 3] > 0
    return float(frame.iterations[covered].mean())


def _report(rows: list[Timing], iterations: dict[str, float], screen, rounds: int, quick: bool, seconds: float) -> str:
    by = {(r.scene, r.variant): r for r in rows}
    shapes = list(dict.fromkeys(r.scene for r in rows))
    ratios = {shape: 1.0 / by[shape, "bare march"].ratio_to_no_effect for shape in shapes}
    spread = {
        shape: (1.0 / by[shape, "bare march"].ratio_high, 1.0 / by[shape, "bare march"].ratio_low) for shape in shapes
    }
    worst = max(ratios.values())
    verdict = "met" if worst <= TARGET_NO_EFFECT_RATIO else "missed"
    lines = [
        "# Renderer effects benchmark",
        "",
        "Written by `extrutool bench effects" + (" --quick" if quick else "") + "`; rerun it to refresh. "
        f"Renderer: {renderer_name()}; {os.cpu_count()} cores"
        + (f", LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}" if "LP_NUM_THREADS" in os.environ else "")
        + f"; Python {platform.python_version()}; total {seconds:.0f} s.",
        "",
        f"Scene: the paper's configuration, a 2 m plane filling most of a {screen[0]}x{screen[1]} screen at 40",
        f"degrees off its normal, a {MAP_SIZE}² map ({', '.join(shapes)}), {STEPS}-step budget, depth {DEPTH} m.",
        f"Each figure is the median of {rounds} frames (draw calls until the rasteriser finished; no uploads or",
        "read-back), timed round-robin with the order shuffled each round; 25th-75th percentile beside it.",
        "Ratios are medians over rounds of a frame's time over the no-effect frame's in the same round, so",
        "the machine's drift from round to round cancels.",
        "",
        "## Target",
        "",
        f"- A scene that enables no effect within {TARGET_NO_EFFECT_RATIO - 1:.0%} of the bare march's frame time: "
        f"**{verdict}**, "
        + ", ".join(
            f"{shape} {ratio:.3f}x (middle half of the paired ratios {spread[shape][0]:.3f}-{spread[shape][1]:.3f})"
            for shape, ratio in ratios.items()
        )
        + ". The bare march draws the same image with the same march, without the composed shader's light loop"
        " and guards; it shares the march, so this measures what the composition adds, not the march itself.",
        "- Mean view-march iterations per covered pixel (no-effect frame): "
        + ", ".join(f"{shape} {value:.2f}" for shape, value in iterations.items())
        + ".",
        "",
        "## Frame time by effect",
        "",
        "| variant | what it compiles or does | "
        + " | ".join(f"{s} ms (IQR)" for s in shapes)
        + " | "
        + " | ".join(f"{s} x no effect" for s in shapes)
        + " | same image |",
        "| --- | --- |" + " ---: |" * (2 * len(shapes)) + " :---: |",
    ]
    for variant in dict.fromkeys(r.variant for r in rows):
        cells = [by[s, variant] for s in shapes]
        same = {True: "yes", False: "**no**", None: "–"}[
            cells[0].same_image if all(c.same_image == cells[0].same_image for c in cells) else False
        ]
        lines.append(
            f"| {variant} | {cells[0].what} | "
            + " | ".join(f"{c.median_ms:.2f} ({c.low_ms:.2f}-{c.high_ms:.2f})" for c in cells)
            + " | "
            + " | ".join(f"{c.ratio_to_no_effect:.3f}" for c in cells)
            + f" | {same} |"
        )
    lines += [
        "",
        "Reading: effects a scene does not use are not compiled, so they cost nothing; these rows are what",
        "each costs when a scene does use it. On llvmpipe (the CPU rasteriser) frame times move by several",
        "per cent from run to run; compare ratios within one run, and expect a GPU to rank costs differently.",
        "",
    ]
    return "\n".join(lines)


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Time every effect and write ``bench-effects.md`` and ``bench-effects.json`` into ``out_dir``."""
    started = time.perf_counter()
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    screen = (512, 384) if quick else (1024, 768)
    rounds = 5 if quick else 40
    shapes = ("shapes",) if quick else ("shapes", "text")
    rows: list[Timing] = []
    for shape in shapes:
        rows += time_scene(shape, screen, rounds, log)
    iterations = {shape: mean_iterations(shape, screen) for shape in shapes}
    text = _report(rows, iterations, screen, rounds, quick, time.perf_counter() - started)
    report = folder / "bench-effects.md"
    write_bytes_atomic(report, text.encode("utf-8"))
    raw = {"screen": screen, "rounds": rounds, "rows": [r.__dict__ for r in rows], "mean_iterations": iterations}
    write_bytes_atomic(folder / "bench-effects.json", json.dumps(raw, indent=1).encode("utf-8"))
    return report


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else "docs", quick="--quick" in sys.argv)
