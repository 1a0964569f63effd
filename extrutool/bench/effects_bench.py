"""``extrutool bench effects``: what each renderer effect costs in frame time.

The paper's configuration (a plane filling most of a 1024 x 768 screen, a 512^2 map, a 30-step
budget) is rendered with the bare march (``shaders/bench/bare_march.frag``: the same march, wall
normal and one light written straight, with none of the composed shader's conditional code),
with the program a scene that enables no effect gets, and with each effect turned on by itself.
Frames are timed round-robin (the order shuffled each round, so drift in the machine's speed
spreads over every variant) and summarised by their median; the ratios to the
no-effect program are the figures to read. Effects that must not change the picture (tiling
logic on a 1 x 1 map, non-square scaling of a square map, double-sided seen from the front,
depth writes on a lone plane, statistics, a chart map with one chart) are checked to give the
same image, pixel for pixel.

The material and extrusion features of the feature key (texture slots, vertex colours and
tangents, alpha modes, unlit, the floor, chart maps) are timed on the same plane with its
primitive changed in memory (:func:`variant_scenes`: ``dataclasses.replace`` on the loaded
scene, procedural textures from numpy), so they run in the same round-robin against the same
no-effect frame.
"""

from __future__ import annotations

import json
import os
import platform
import random
import statistics
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from extrutool.baking.bake import bake
from extrutool.baking.charts import CHART_MAP_SIZE, MAX_DISTANCE
from extrutool.bench import scenes
from extrutool.bench.variants import BARE_MARCH, SURFACE, VariantRenderer
from extrutool.core.camera import Camera
from extrutool.core.fileio import write_bytes_atomic
from extrutool.demo import builtin
from extrutool.extrude.apply import apply, save_asset
from extrutool.gltf.materials import TextureRef
from extrutool.gltf.scene import Scene, load_scene
from extrutool.render.context import renderer_name
from extrutool.render.features import DEFAULT_REFINE_STEPS, RenderFeatures
from extrutool.render.options import RenderOptions, default_light
from extrutool.render.renderer import Frame, features_for

MAP_SIZE = 512
STEPS = 30  # the paper's budget
DEPTH = 0.08
OUTWARD_TEXELS = 2.0
TARGET_NO_EFFECT_RATIO = 1.05  # a scene that enables no effect, against the bare march
TEXTURE_SIZE = 512  # the material rows' textures, RGBA8
EMISSIVE_FACTOR = (0.25, 0.22, 0.18)  # times the emissive texture: a glow that shows, not one that saturates
SECOND_UV_SCALE = 2.0  # TEXCOORD_1 of the second-UV-set row: TEXCOORD_0 scaled, so the two sets' Jacobians differ
#: The material rows' textures, by the glTF texture index their TextureRefs name (Scene.textures).
BASE_COLOR, BASE_COLOR_ALPHA, METALLIC_ROUGHNESS, NORMAL, OCCLUSION, EMISSIVE = range(6)


@dataclass(frozen=True)
class Variant:
    """One program to time: a feature key change, frame settings, or another fragment shader."""

    name: str
    what: str
    adjust: Callable[[RenderFeatures], RenderFeatures] | None = None
    settings: Callable[[RenderOptions], RenderOptions] | None = None
    fragment: str = SURFACE
    scene: str = "plain"  # which of variant_scenes() it is drawn on
    same_image: bool = False  # must give the no-effect image exactly


def _force(**flags: bool) -> Callable[[RenderFeatures], RenderFeatures]:
    return lambda features: replace(features, **flags)


#: The material and extrusion features, each on a scene of its own (:func:`variant_scenes`).
MATERIAL_VARIANTS = (
    Variant(
        "base colour texture",
        f"a {TEXTURE_SIZE}² sRGB base colour texture, mipmapped, read at the hit (FEATURE_BASE_COLOR_TEXTURE)",
        scene="base colour",
    ),
    Variant(
        "all five textures",
        "base colour, metallic-roughness, normal (frame from screen derivatives), occlusion, emissive",
        scene="all textures",
    ),
    Variant(
        "metallic-roughness texture",
        "metalness (B) and roughness (G) read from a texture, factors 1 (FEATURE_METALLIC_ROUGHNESS_TEXTURE)",
        scene="metallic-roughness",
    ),
    Variant(
        "occlusion texture",
        "ambient occlusion (R) read from a texture, strength 1 (FEATURE_OCCLUSION_TEXTURE)",
        scene="occlusion",
    ),
    Variant(
        "emissive texture",
        "an sRGB emissive texture times a dim emissive factor (FEATURE_EMISSIVE_TEXTURE)",
        scene="emissive",
    ),
    Variant(
        "second UV set",
        f"the base colour texture read through TEXCOORD_1 (TEXCOORD_0 times {SECOND_UV_SCALE:g}): the march's "
        "displacement taken into it through the two sets' screen-space Jacobians",
        scene="second UV set",
    ),
    Variant(
        "normal map, no TANGENT",
        "a normal texture, its frame from screen derivatives of position and UV",
        scene="normal",
    ),
    Variant(
        "normal map, TANGENT",
        "a normal texture, its frame from the mesh's TANGENT (FEATURE_VERTEX_TANGENTS)",
        scene="normal, tangents",
    ),
    Variant(
        "vertex colours",
        "COLOR_0, all 1.0, times the base colour (FEATURE_VERTEX_COLORS)",
        # Not same_image: times one, but the interpolated 1.0 and the multiply's rounding move
        # a pixel or so by a level (one at 1024x768 on the text map, on llvmpipe).
        scene="vertex colours",
    ),
    Variant(
        "alpha MASK",
        "the base colour texture with alpha, half its squares under the 0.5 cutoff: discarded there",
        scene="mask",
    ),
    Variant(
        "alpha BLEND",
        "the same texture's alpha blended over the background (half its squares 25% opaque)",
        scene="blend",
    ),
    Variant("unlit", "KHR_materials_unlit: the base colour as it is, no light (FEATURE_UNLIT)", scene="unlit"),
    Variant("floor", "rays that meet no shape draw the floor (FEATURE_FLOOR): every pixel drawn", scene="floor"),
    Variant(
        "floor + shadows",
        "the floor, with a shadow march from every floor and wall pixel",
        settings=lambda s: replace(s, shadows=True),
        scene="floor",
    ),
    Variant(
        "charts",
        f"a {CHART_MAP_SIZE}² chart map with one chart over the UV square, read at each step (FEATURE_CHARTS)",
        scene="charts",
        same_image=True,
    ),
)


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
            scene="outward",
        ),
        Variant(
            f"outward {OUTWARD_TEXELS:g}, refine {DEFAULT_REFINE_STEPS}",
            "outward extrusion, default bisection",
            scene="outward",
        ),
        Variant(
            f"outward {OUTWARD_TEXELS:g}, refine 8",
            "outward extrusion, 8 bisection steps",
            settings=lambda s: replace(s, refine_steps=8),
            scene="outward",
        ),
        *MATERIAL_VARIANTS,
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


def material_textures(size: int = TEXTURE_SIZE) -> dict[int, np.ndarray]:
    """Procedural RGBA8 textures for the material rows, by texture index: smooth colour and a
    checkerboard of squares (an eighth of the texture each), so minification, the mipmaps and
    alpha all have something to do. Row 0 is v = 0, as glTF images are."""
    v, u = (np.mgrid[0:size, 0:size] + 0.5) / size
    squares = (np.floor(8 * u) + np.floor(8 * v)) % 2 == 0
    wave = 2 * np.pi * 8

    def rgba(*channels: np.ndarray) -> np.ndarray:
        return np.clip(np.rint(np.stack(channels, axis=-1) * 255), 0, 255).astype(np.uint8)

    ones = np.ones_like(u)
    red = 0.55 + 0.4 * np.sin(2 * np.pi * 3 * u)
    green = 0.55 + 0.4 * np.sin(2 * np.pi * 2 * v)
    blue = 0.5 + 0.3 * squares
    # Bumps h = 0.6 sin(wave u) sin(wave v) / wave, slopes up to 0.6. A glTF normal map's +Y
    # points up the image, towards -v, so n = normalize(-dh/du, +dh/dv, 1).
    dh_du = 0.6 * np.cos(wave * u) * np.sin(wave * v)
    dh_dv = 0.6 * np.sin(wave * u) * np.cos(wave * v)
    normal = np.stack([-dh_du, dh_dv, ones], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    return {
        BASE_COLOR: rgba(red, green, blue, ones),
        BASE_COLOR_ALPHA: rgba(red, green, blue, np.where(squares, 1.0, 0.25)),
        METALLIC_ROUGHNESS: rgba(ones, 0.25 + 0.7 * v, squares.astype(float), ones),  # G roughness, B metal
        NORMAL: rgba(*(0.5 + 0.5 * np.moveaxis(normal, -1, 0)), ones),
        OCCLUSION: rgba(0.6 + 0.4 * np.sin(np.pi * u) * np.sin(np.pi * v), ones, ones, ones),  # R occlusion
        EMISSIVE: rgba(squares * u, squares * v, squares * 0.5, ones),
    }


def one_chart_map(size: int = CHART_MAP_SIZE) -> np.ndarray:
    """A chart map (docs/rendering.md, "Floors, engraving and charts") with one chart over the
    whole UV square: R + 256 G = 1 (chart 0) everywhere, B at its cap (no other chart anywhere
    near), A 255. Every step of the march reads it and none is shortened by it, since the
    extrusion map's own distances stop well short of its cap."""
    pixels = np.zeros((size, size, 4), np.uint8)
    pixels[..., 0] = 1
    pixels[..., 2] = MAX_DISTANCE
    pixels[..., 3] = 255
    return pixels


def variant_scenes(plain: Scene, grown: Scene) -> dict[str, Scene]:
    """Every scene a :class:`Variant` names, by name: the plain and the outward assets as
    loaded, and the plain one with its primitive's material, mesh, extrusion or chart map
    changed in memory (no glTF is written for them)."""
    (primitive,) = plain.primitives
    plain_key = features_for(primitive)
    if plain_key != RenderFeatures(extrusion=True).canonical():
        # E.g. apply()'s fallback textures for other viewers (a MASK base colour and a normal
        # map), which the loader leaves out: kept, the no-effect frame would read them, and the
        # bare march, which shades with the factors alone, would draw another image.
        raise RuntimeError(f"bench effects: the plain scene's primitive enables more than the march: {plain_key}")
    textures = material_textures()
    surface, mesh, extrusion = primitive.material, primitive.mesh, primitive.extrusion

    def changed(**fields: object) -> Scene:
        return replace(plain, primitives=(replace(primitive, **fields),), textures=textures)

    textured = replace(surface, base_color_texture=TextureRef(BASE_COLOR))
    alpha = replace(surface, base_color_texture=TextureRef(BASE_COLOR_ALPHA), alpha_cutoff=0.5)
    normal_mapped = replace(surface, normal_texture=TextureRef(NORMAL))
    # Factors of 1 where a texture multiplies them, so the texture's values are what shades.
    all_five = replace(
        textured,
        metallic=1.0,
        roughness=1.0,
        emissive=EMISSIVE_FACTOR,
        metallic_roughness_texture=TextureRef(METALLIC_ROUGHNESS),
        normal_texture=TextureRef(NORMAL),
        occlusion_texture=TextureRef(OCCLUSION),
        emissive_texture=TextureRef(EMISSIVE),
    )
    # A second UV set that is not the extrusion's: the shader maps the march's displacement into
    # it through the two sets' screen-space Jacobians (shaders/material.glsl, slot_coords).
    first_uvs = mesh.uv_sets[0] if mesh.uv_sets else mesh.uvs
    two_uv_sets = replace(mesh, uv_sets=(first_uvs, (SECOND_UV_SCALE * first_uvs).astype(np.float32)))
    without_tangents = replace(mesh, tangents=None)
    tangents = mesh.tangents
    if tangents is None:  # apply() writes TANGENT; a plane's is +u, right-handed, wherever it is missing
        tangents = np.tile(np.array([1.0, 0.0, 0.0, 1.0], np.float32), (len(mesh.positions), 1))
    return {
        "plain": plain,
        "outward": grown,
        "base colour": changed(material=textured),
        "all textures": changed(material=all_five, mesh=without_tangents),
        "metallic-roughness": changed(
            material=replace(
                surface, metallic=1.0, roughness=1.0, metallic_roughness_texture=TextureRef(METALLIC_ROUGHNESS)
            )
        ),
        "occlusion": changed(material=replace(surface, occlusion_texture=TextureRef(OCCLUSION))),
        "emissive": changed(material=replace(surface, emissive=EMISSIVE_FACTOR, emissive_texture=TextureRef(EMISSIVE))),
        "second UV set": changed(
            material=replace(surface, base_color_texture=TextureRef(BASE_COLOR, tex_coord=1)), mesh=two_uv_sets
        ),
        "normal": changed(material=normal_mapped, mesh=without_tangents),
        "normal, tangents": changed(material=normal_mapped, mesh=replace(mesh, tangents=tangents)),
        "vertex colours": changed(mesh=replace(mesh, colors=np.ones((len(mesh.positions), 4), np.float32))),
        "mask": changed(material=replace(alpha, alpha_mode="MASK")),
        "blend": changed(material=replace(alpha, alpha_mode="BLEND")),
        "unlit": changed(material=replace(surface, unlit=True)),
        "floor": changed(extrusion=replace(extrusion, floor=True)),
        "charts": changed(chart_pixels=one_chart_map()),
    }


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
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch, ExitStack() as stack:
        every_scene = variant_scenes(_scene(shape, 0.0, Path(scratch)), _scene(shape, OUTWARD_TEXELS, Path(scratch)))
        # One renderer per scene, each uploaded once, before any frame is timed.
        renderers = {
            name: stack.enter_context(VariantRenderer(every_scene[name]))
            for name in dict.fromkeys(variant.scene for variant in chosen)
        }

        def draw(variant: Variant) -> Frame:
            settings = variant.settings(base) if variant.settings else base
            return renderers[variant.scene].render_variant(settings, adjust=variant.adjust, fragment=variant.fragment)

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
        *_material_reading(by, shapes),
        "",
    ]
    return "\n".join(lines)


def _material_reading(by: dict[tuple[str, str], Timing], shapes: list[str]) -> list[str]:
    """What the material and extrusion rows mean, with the coverage they change (wrapped as the
    report's other paragraphs are)."""
    names = [variant.name for variant in MATERIAL_VARIANTS if (shapes[0], variant.name) in by]
    if not names:
        return []

    def share(variant: str) -> str:
        return ", ".join(
            f"{shape} {by[shape, variant].covered / by[shape, 'no effect'].covered:.2f}x" for shape in shapes
        )

    same = [name for name in names if by[shapes[0], name].same_image is not None]
    drawn = "; ".join(
        f"{name} draws {share(name)} the no-effect frame's pixels" for name in ("alpha MASK", "floor") if name in names
    )
    text = (
        f"The rows from {names[0]} on draw the same plane with its material (to unlit), its mesh's "
        "attributes (a second UV set, TANGENT, COLOR_0), its extrusion (floor) or its chart map changed in "
        "memory, timed in the same rounds against the same no-effect frame: each is what a material that "
        "uses the feature costs. A material that does not use it compiles none of it, so the no-effect "
        "frame is unchanged by it. The alpha rows and the second UV set read the base colour texture too: "
        "their cost over that row is the alpha mode's, or the second set's (its Jacobian and one more "
        "attribute). Some change how many pixels "
        f"are drawn, which is part of what they cost: {drawn} (with a floor every pixel of the plane is "
        "drawn; without one the misses are discarded, after their march). "
        + (
            "Of these rows only "
            + ", ".join(same)
            + " must give the no-effect image exactly, and is checked for it (a chart map with one chart, "
            "at its distance cap, stops no ray and shortens no step: the extrusion map's distances stay far "
            "below it); the others change the picture by design, except vertex colours of 1.0, which multiply "
            "by one but may move a pixel by a level where the interpolated 1.0 rounds."
            if same
            else ""
        )
    )
    return textwrap.wrap(text, width=100, break_on_hyphens=False)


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
