"""``extrutool bench render``: what accuracy costs in time, technique by technique.

The paper's Table 2 configurations (screens 800x600 and 1024x768, maps 512² and 1024², a text
map and a shapes map, a plane filling most of the screen), at several view angles, for every
technique (extrusion mapping and the height-field methods it compares itself with) and step
budget: frame time (median of synchronised frames, timed round-robin), mean iterations per
covered pixel, coverage intersection-over-union and mean depth error against an exact ray cast
through the solid the map holds (:mod:`extrutool.bench.truth`). Writes a Markdown report with
the paper's figures quoted as ratios to relief mapping, accuracy-against-time plots and a
picture grid like the paper's Figure 5. Long runs show their progress and, interrupted, write
what they have.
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
from contextlib import ExitStack
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from extrutool.baking.bake import bake
from extrutool.bench import scenes
from extrutool.bench.truth import cast, quad_frame
from extrutool.bench.variants import ONE_READ as ONE_READ_FRAGMENT
from extrutool.bench.variants import VariantRenderer
from extrutool.core.camera import Camera
from extrutool.core.fileio import atomic_output, write_bytes_atomic
from extrutool.core.images import write_image
from extrutool.demo import builtin
from extrutool.extrude.apply import apply, save_asset
from extrutool.gltf.scene import load_scene
from extrutool.render.context import renderer_name
from extrutool.render.features import TECHNIQUES, WALL_NORMALS
from extrutool.render.options import RenderOptions
from extrutool.render.preview import contact_sheet

DEPTH = 0.1  # metres, on a 2 m plane
FLOOR = "floor"  # the round-robin's entry for the plane without a march (Row.floor_ms)
ONE_READ = "one read"  # the round-robin's entry for the plane and one map read per pixel (Row.one_read_ms)
FOV_DEG = 50.0
IOU_EQUAL = 0.995  # "equal accuracy" for the speed comparison
REFERENCE_SIZE = {False: 4096, True: 1024}  # the analytic shapes' raster for the knobs (by quick)
#: The paper's Table 2 (frames per second; Pentium IV 3 GHz, GeForce 7600GS, 30 steps).
PAPER_TABLE_2 = {
    "extrusion": {(800, 512): 105, (800, 1024): 95, (1024, 512): 98, (1024, 1024): 74},
    "relief": {(800, 512): 78, (800, 1024): 38, (1024, 512): 66, (1024, 1024): 37},
    "pom": {(800, 512): 69, (800, 1024): 35, (1024, 512): 56, (1024, 1024): 35},
    "cone": {(800, 512): 72, (800, 1024): 47, (1024, 512): 49, (1024, 1024): 36},
}
FULL = {
    "configs": [
        (screen, size, shape)
        for screen in ((800, 600), (1024, 768))
        for size in (512, 1024)
        for shape in ("text", "shapes")
    ],
    "angles": (30.0, 60.0, 80.0),
    "budgets": (4, 8, 16, 30, 64),
    "rounds": 5,
}
QUICK = {"configs": [((512, 384), 512, "text")], "angles": (45.0,), "budgets": (8, 30), "rounds": 3}


@dataclass
class Row:
    screen: str
    map_size: int
    shape: str
    angle: float
    technique: str
    steps: int
    frame_ms: float
    mean_iterations: float
    iou: float
    depth_error: float  # mean |depth - true depth| over pixels both hit, in units of the extrusion depth
    normal_error_deg: float | None = None  # mean wall-normal angle (text maps only: their walls are texel faces)
    # The same frame with the march compiled out (the plane drawn, interpolated and lit): the work
    # every technique's frame does whatever its march costs. Timed in the same round-robin.
    floor_ms: float | None = None
    # The plane drawn and the map read once per pixel, where the view ray enters it (shaders/bench/one_read.frag):
    # the least any technique here does, so no frame of theirs can be shorter. Same round-robin.
    one_read_ms: float | None = None


class Progress:
    """A one-line bar with the time left, on stderr; plain lines when stderr is not a terminal."""

    def __init__(self, total: int, log: Callable[[str], None]) -> None:
        self.total, self.done, self.log = total, 0, log
        self.started = time.perf_counter()
        self.tty = sys.stderr.isatty()

    def step(self, what: str) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.started
        left = elapsed / self.done * (self.total - self.done)
        bar = "#" * round(30 * self.done / self.total)
        line = f"bench render [{bar:<30}] {self.done}/{self.total} {what}, about {left:.0f} s left"
        if self.tty:
            sys.stderr.write("\r" + line[:150].ljust(150) + ("" if self.done < self.total else "\n"))
            sys.stderr.flush()
        elif self.done == self.total or self.done % max(1, self.total // 10) == 0:
            self.log(line)


def _camera(angle: float) -> Camera:
    t = np.radians(angle)
    distance = 2.35
    eye = (0.0, -distance * np.sin(t), distance * np.cos(t))
    return Camera(eye, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), fov_deg=FOV_DEG, near=0.05, far=10.0)


def _scene(emap, folder: Path):
    """The 2 m plane with ``emap`` applied, as written and read back; step budgets are set per frame."""
    path = folder / "plane.glb"
    save_asset(apply(builtin.quad(2.0, 2.0), emap, depth=DEPTH), path)
    return load_scene(path)


def _no_march(features):
    return replace(features, extrusion=False)


def _timed_frame(renderer: VariantRenderer, settings: RenderOptions, entry: str) -> float:
    """Milliseconds of one frame of a technique, of the floor (the plane with no march) or of the
    one-read frame (the plane and one map read per pixel)."""
    if entry == FLOOR:
        return renderer.render_variant(settings, adjust=_no_march).frame_ms
    if entry == ONE_READ:
        return renderer.render_variant(settings, fragment=ONE_READ_FRAGMENT).frame_ms
    return renderer.render(replace(settings, technique=entry)).frame_ms


def _measure(renderer, settings, truth, technique: str, walls_are_texel_faces: bool):
    """(IoU, depth error, mean iterations, mean wall-normal error or None) of one technique."""
    frame = renderer.render(replace(settings, stats=True, technique=technique))
    covered = frame.image[..., 3] == 255
    union = np.count_nonzero(covered | truth.hit)
    iou = np.count_nonzero(covered & truth.hit) / union if union else 1.0
    both = covered & truth.hit
    depth_error = float(np.mean(np.abs(frame.hit_depth[both] - truth.depth[both]))) if both.any() else 0.0
    iterations = float(frame.iterations[covered].mean()) if covered.any() else 0.0
    normal_error = None
    if walls_are_texel_faces:  # curved outlines' true walls are not the texel faces the cast hits
        shown = renderer.render(replace(settings, debug="normals", technique=technique)).image
        ours = shown[..., :3].astype(np.float64) / 255.0 * 2.0 - 1.0
        ours /= np.maximum(np.linalg.norm(ours, axis=-1, keepdims=True), 1e-9)
        walls = both & (truth.depth > 0)
        if walls.any():
            cosine = np.clip(np.sum(ours[walls] * truth.normal[walls], axis=-1), -1.0, 1.0)
            normal_error = float(np.degrees(np.arccos(cosine)).mean())
    return iou, depth_error, iterations, normal_error


@dataclass
class Knob:
    knob: str
    setting: str
    frame_ms: float
    mean_iterations: float
    iou: float | None  # against the analytic shape (a fine raster of it); None where not comparable
    note: str = ""
    normal_error_deg: float | None = None  # mean wall-normal angle, where the walls are texel faces


def knob_rows(quick: bool, log: Callable[[str], None], knobs: list[Knob] | None = None) -> list[Knob]:
    """The bake and render knobs that trade accuracy for time, on one scene (extrusion mapping,
    30 steps): map resolution, map precision, distance method, outward extrusion, shadows; and
    where wall normals come from, on the text map (whose walls are texel faces, so the exact cast
    gives their true normals)."""
    screen, angle, rounds = ((512, 384), 45.0, 3) if quick else ((1024, 768), 60.0, 7)
    camera = _camera(angle)
    quad = builtin.quad(2.0, 2.0)
    frame = quad_frame(quad.positions[quad.indices[0]], quad.uvs[quad.indices[0]], quad.normals[0], DEPTH)
    reference = cast(scenes.shapes_mask(REFERENCE_SIZE[quick]), frame, camera, screen)
    settings = RenderOptions(size=screen, camera=camera)
    variants: list[tuple[str, str, object, dict, str]] = []  # knob, setting, scene, settings changes, note
    sizes = (256, 512) if quick else (256, 512, 1024, 2048)
    knobs = [] if knobs is None else knobs  # filled knob by knob: an interrupted run keeps the finished ones
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch:
        folder = Path(scratch)

        def scene_of(emap, outward: float = 0.0, pixels=None):
            path = folder / "knob.glb"
            save_asset(apply(quad, emap, depth=DEPTH, max_steps=30, outward=outward), path)
            scene = load_scene(path)
            if pixels is None:
                return scene
            return replace(scene, primitives=tuple(replace(p, map_pixels=pixels) for p in scene.primitives))

        for size in sizes:
            variants.append(("map resolution", f"{size}²", scene_of(bake(scenes.shapes_mask(size))), {}, ""))
        base = bake(scenes.shapes_mask(512))
        for bits, pixels in ((8, None), (16, base.to_rgba(16).astype(np.float32) / 65535.0), (32, base.to_rgba(32))):
            label = {8: "8-bit PNG", 16: "16-bit levels (float texture)", 32: "float"}[bits]
            variants.append(("map precision (512²)", label, scene_of(base, pixels=pixels), {}, ""))
        for method in ("exact", "4sed", "subpixel"):
            shape = scenes.shapes_coverage(512) if method == "subpixel" else scenes.shapes_mask(512)
            variants.append(("distance method (512²)", method, scene_of(bake(shape, method=method)), {}, ""))
        for outward in (0.0, 2.0, 4.0):
            note = "" if outward == 0 else "the grown shape: not compared with the plain one"
            variants.append(("outward extrusion (512²)", f"{outward:g} texels", scene_of(base, outward), {}, note))
        for shadows in (False, True):
            label = "on" if shadows else "off"
            variants.append(("self-shadowing (512²)", label, scene_of(base), {"shadows": shadows}, ""))
        text = bake(scenes.text_mask(512))
        text_truth = cast(text.shape, frame, camera, screen)
        for wall_normals in WALL_NORMALS:
            note = "text 512²; IoU and wall-normal error against its exact cast (its walls are texel faces)"
            variants.append(("wall normals", wall_normals, scene_of(text), {"wall_normals": wall_normals}, note))
        groups: dict[str, list[tuple[str, object, dict, str]]] = {}
        for knob, setting, scene, changes, note in variants:
            groups.setdefault(knob, []).append((setting, scene, changes, note))
        order = random.Random(20061214)
        for knob, members in groups.items():
            # A knob's settings side by side: each its own scene, all open at once, timed round-robin.
            with ExitStack() as opened:
                renderers = [opened.enter_context(VariantRenderer(scene)) for _, scene, _, _ in members]
                chosen = [replace(settings, **changes) for _, _, changes, _ in members]
                accuracy = []
                for renderer, frame_settings, (_, _, _, note) in zip(renderers, chosen, members, strict=True):
                    if knob == "wall normals":
                        iou, _, iterations, normal_error = _measure(
                            renderer, frame_settings, text_truth, "extrusion", True
                        )
                    else:
                        stats = renderer.render(replace(frame_settings, stats=True))
                        covered = stats.image[..., 3] == 255
                        iterations = float(stats.iterations[covered].mean())
                        union = np.count_nonzero(covered | reference.hit)
                        iou = None if note else (np.count_nonzero(covered & reference.hit) / union if union else 1.0)
                        normal_error = None
                    accuracy.append((iterations, iou, normal_error))
                for renderer, frame_settings in zip(renderers, chosen, strict=True):
                    renderer.render(frame_settings)  # the timed program's first draw, not timed
                times: list[list[float]] = [[] for _ in members]
                for _ in range(rounds):
                    for i in order.sample(range(len(members)), len(members)):
                        times[i].append(renderers[i].render(chosen[i]).frame_ms)
            for (setting, _, _, note), taken, (iterations, iou, normal_error) in zip(
                members, times, accuracy, strict=True
            ):
                knobs.append(Knob(knob, setting, statistics.median(taken), iterations, iou, note, normal_error))
                log(f"bench render: knob {knob} = {setting}: {knobs[-1].frame_ms:.2f} ms")
    return knobs


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Run the render benchmark and write ``bench-render.{md,json,png}`` and the picture grid."""
    try:
        import matplotlib  # noqa: F401 - checked now, not after minutes of timing
    except ImportError:
        from extrutool.core.errors import ExtrutoolError

        raise ExtrutoolError("the benchmark's plot needs matplotlib: pip install 'extrutool[bench]'") from None
    plan = QUICK if quick else FULL
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rows: list[Row] = []
    grid: dict[str, np.ndarray] = {}
    progress = Progress(len(plan["configs"]) * len(plan["angles"]) * len(plan["budgets"]), log)
    order = random.Random(20061213)
    interrupted = False
    knobs: list[Knob] = []
    truths: dict = {}
    try:
        for screen, size, shape in plan["configs"]:
            mask = scenes.text_mask(size) if shape == "text" else scenes.shapes_mask(size)
            emap = bake(mask)
            quad = builtin.quad(2.0, 2.0)
            frame = quad_frame(quad.positions[quad.indices[0]], quad.uvs[quad.indices[0]], quad.normals[0], DEPTH)
            with (
                tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch,
                VariantRenderer(_scene(emap, Path(scratch))) as renderer,
            ):
                for steps in plan["budgets"]:
                    for angle in plan["angles"]:
                        camera = _camera(angle)
                        if (size, shape, screen, angle) not in truths:
                            truths[size, shape, screen, angle] = cast(emap.shape, frame, camera, screen)
                        truth = truths[size, shape, screen, angle]
                        settings = RenderOptions(size=screen, camera=camera, max_steps=steps)
                        measured = {t: _measure(renderer, settings, truth, t, shape == "text") for t in TECHNIQUES}
                        entries = (*TECHNIQUES, FLOOR, ONE_READ)
                        times: dict[str, list[float]] = {t: [] for t in entries}
                        for entry in entries:  # warm-up: compile and first draw
                            _timed_frame(renderer, settings, entry)
                        for _ in range(plan["rounds"]):
                            for entry in order.sample(list(entries), len(entries)):
                                times[entry].append(_timed_frame(renderer, settings, entry))
                        for technique in TECHNIQUES:
                            iou, depth_error, iterations, normal_error = measured[technique]
                            rows.append(
                                Row(
                                    f"{screen[0]}x{screen[1]}",
                                    size,
                                    shape,
                                    angle,
                                    technique,
                                    steps,
                                    statistics.median(times[technique]),
                                    iterations,
                                    iou,
                                    depth_error,
                                    normal_error,
                                    statistics.median(times[FLOOR]),
                                    statistics.median(times[ONE_READ]),
                                )
                            )
                        if steps == 30 and screen[0] >= 1024 and size == 512 and shape == "shapes" and angle == 60.0:
                            grid = {t: renderer.render(replace(settings, technique=t)).image for t in TECHNIQUES}
                        progress.step(f"{shape} {size}² {screen[0]}x{screen[1]} {steps} steps {angle:g} deg")
        knob_rows(quick, log, knobs)
    except KeyboardInterrupt:
        interrupted = True
        log("bench render: interrupted; writing the results so far")
    seconds = time.perf_counter() - started
    if rows:
        with atomic_output(folder / "bench-render.png") as plot:
            _plot(rows, plot)
        if grid:
            sheet = contact_sheet(grid, 3)
            write_image(sheet[::2, ::2], folder / "bench-render-figure5.png")
    report = folder / "bench-render.md"
    text = _report(rows, plan, quick, seconds, interrupted, bool(grid)) + _knob_report(knobs)
    write_bytes_atomic(report, text.encode("utf-8"))
    raw = {"rows": [asdict(r) for r in rows], "knobs": [asdict(k) for k in knobs]}
    write_bytes_atomic(folder / "bench-render.json", json.dumps(raw, indent=1).encode("utf-8"))
    return report


def _plot(rows: list[Row], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    screen = max({r.screen for r in rows}, key=lambda s: int(s.split("x")[0]))
    size = min(r.map_size for r in rows)
    shape = "shapes" if any(r.shape == "shapes" for r in rows) else rows[0].shape
    angles = sorted({r.angle for r in rows})
    figure, axes = plt.subplots(1, len(angles), figsize=(5 * len(angles), 4), squeeze=False)
    for axis, angle in zip(axes[0], angles, strict=True):
        for technique in TECHNIQUES:
            picked = sorted(
                (
                    r
                    for r in rows
                    if (r.screen, r.map_size, r.shape, r.angle, r.technique) == (screen, size, shape, angle, technique)
                ),
                key=lambda r: r.steps,
            )
            if picked:
                axis.plot([r.frame_ms for r in picked], [r.iou for r in picked], "o-", label=technique)
                for r in picked:
                    axis.annotate(str(r.steps), (r.frame_ms, r.iou), fontsize=7)
        axis.axhline(IOU_EQUAL, color="grey", linewidth=0.8, linestyle="--")
        axis.set_title(f"{shape} {size}², {screen}, {angle:g} degrees")
        axis.set_xlabel("frame time (ms, llvmpipe)")
        axis.set_ylabel("coverage IoU against the exact cast")
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, format="png", dpi=90)
    plt.close(figure)


def _report(rows: list[Row], plan: dict, quick: bool, seconds: float, interrupted: bool, grid: bool) -> str:
    command = "extrutool bench render" + (" --quick" if quick else "")
    comparisons = _equal_accuracy(rows)
    lines = [
        "# Render benchmark: what accuracy costs in time",
        "",
        f"Written by `{command}`; rerun it to refresh. Renderer: {renderer_name()}; {os.cpu_count()} cores"
        + (f", LP_NUM_THREADS={os.environ['LP_NUM_THREADS']}" if "LP_NUM_THREADS" in os.environ else "")
        + f"; Python {platform.python_version()}; total {seconds:.0f} s"
        + (" (**interrupted**: the rows below are what was measured before)" if interrupted else "")
        + ".",
        "",
        f"A 2 m plane, {DEPTH} m deep, filling most of the screen; the camera {FOV_DEG:g} degrees wide, the angle off",
        "the plane's normal. Frame time: the median of "
        f"{plan['rounds']} synchronised frames per technique, timed round-robin. Accuracy: against an exact",
        "ray cast through the solid the map holds (no sampling, no budget); depth error in units of the",
        "extrusion depth, over pixels both hit; wall normal error against the walls the cast hits, for the text",
        "maps only (their walls are texel faces; a curved outline's true walls are not). Iterations count search",
        "steps; relief mapping's and relaxed cone stepping's 6 binary steps and POM's secant step come on top.",
        "",
        "## Targets",
        "",
        *_targets(rows, comparisons, quick, seconds, interrupted),
        "",
        *_misses(comparisons[0]),
        "## The paper's Table 2, as frame-time ratios to relief mapping (30 steps)",
        "",
        "| technique | paper 800x600 512² | paper 800x600 1024² | paper 1024x768 512² | paper 1024x768 1024² "
        "| measured here (median over maps, shapes and angles) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for technique in TECHNIQUES:
        keys = ((800, 512), (800, 1024), (1024, 512), (1024, 1024))
        paper = [
            f"{PAPER_TABLE_2['relief'][key] / PAPER_TABLE_2[technique][key]:.2f}" if technique in PAPER_TABLE_2 else "–"
            for key in keys
        ]
        ratios = []
        for r in rows:
            if r.technique == technique and r.steps == 30:
                relief = _find(rows, r, "relief")
                if relief is not None:
                    ratios.append(r.frame_ms / relief.frame_ms)
        measured = f"{statistics.median(ratios):.2f}" if ratios else "–"
        lines.append(f"| {technique} | " + " | ".join(paper) + f" | {measured} |")
    lines += [
        "",
        "Ratios below 1 are faster than relief mapping. The paper's figures are frames per second on a",
        "GeForce 7600GS (2006); the ones here are frame times on Mesa's CPU rasteriser, where a bilinear",
        "fetch costs more than a nearest one and there is no parallel hardware to hide divergence, so",
        "compare the ordering, not the size, of the ratios.",
        "",
        "![coverage IoU against frame time](bench-render.png)",
        "",
    ]
    if grid:
        lines += [
            "The paper's Figure 5, rendered here (1024x768, shapes 512², 30 steps, 60 degrees; extrusion, relief, POM,",
            "cone and relaxed cone, left to right, top to bottom):",
            "",
            "![the four techniques](bench-render-figure5.png)",
            "",
        ]
    lines += [
        "## All measurements",
        "",
        "The floor is the same scene's frame with the march compiled out (the plane drawn and lit); the one-read",
        "frame draws the plane and reads the map once per pixel, nothing more. Both are timed in the same",
        "round-robin: what every technique's frame costs before its march, and the least it can cost.",
        "",
        "| screen | map | angle | technique | steps | ms | floor ms | one read ms | iterations | IoU | depth error "
        "| wall normal error (deg) |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r.screen} | {r.shape} {r.map_size}² | {r.angle:g} | {r.technique} | {r.steps} | {r.frame_ms:.2f} | "
            + ("–" if r.floor_ms is None else f"{r.floor_ms:.2f}")
            + " | "
            + ("–" if r.one_read_ms is None else f"{r.one_read_ms:.2f}")
            + f" | {r.mean_iterations:.2f} | {r.iou:.4f} | {r.depth_error:.4f} | "
            + ("–" if r.normal_error_deg is None else f"{r.normal_error_deg:.2f}")
            + " |"
        )
    lines.append("")
    return "\n".join(lines)


def _knob_report(knobs: list[Knob]) -> str:
    if not knobs:
        return ""
    lines = [
        "",
        "## The bake and render knobs (extrusion mapping, 30 steps, shapes map; wall normals on the text map)",
        "",
        "Each knob on its own against its default, its settings timed round-robin (medians); accuracy is",
        "coverage IoU against the analytic shapes (a 4096² raster of their polygons, 1024² with --quick, cast",
        "exactly), so map resolution and precision count too. Wall normals are compared on the text map, whose",
        "walls are texel faces: there the exact cast gives the true normals.",
        "",
        "| knob | setting | ms | iterations | IoU | wall normal error (deg) | |",
        "| --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for k in knobs:
        iou = "–" if k.iou is None else f"{k.iou:.4f}"
        normals = "–" if k.normal_error_deg is None else f"{k.normal_error_deg:.2f}"
        lines.append(
            f"| {k.knob} | {k.setting} | {k.frame_ms:.2f} | {k.mean_iterations:.2f} | {iou} | {normals} | {k.note} |"
        )
    lines.append("")
    return "\n".join(lines)


def _find(rows: list[Row], like: Row, technique: str, steps: int | None = None) -> Row | None:
    for r in rows:
        if (r.screen, r.map_size, r.shape, r.angle, r.technique, r.steps) == (
            like.screen,
            like.map_size,
            like.shape,
            like.angle,
            technique,
            like.steps if steps is None else steps,
        ):
            return r
    return None


def _scenes(rows: list[Row]) -> list[list[Row]]:
    """The rows grouped by scene (screen, map, angle), in a fixed order."""
    grouped: dict[tuple, list[Row]] = {}
    for r in rows:
        grouped.setdefault((r.screen, r.map_size, r.shape, r.angle), []).append(r)
    return [grouped[key] for key in sorted(grouped)]


@dataclass(frozen=True)
class Comparison:
    """One scene's equal-accuracy comparison: extrusion mapping and another technique, each at
    its fastest frame reaching IOU_EQUAL."""

    ours: Row
    theirs: Row
    # Extrusion mapping's fastest frame in the scene at any budget, whatever its accuracy: each
    # budget measured, the accurate ones too, cost at least this, so where even this is over a
    # third of theirs, none of them gives 3x (the budget is not what costs there).
    cheapest_ours: Row
    one_read_ms: float | None  # the scene's one-read frame, pooled over its step budgets

    @property
    def ratio(self) -> float:
        return self.theirs.frame_ms / self.ours.frame_ms

    @property
    def fastest_under_a_third(self) -> bool:
        """Whether extrusion mapping's fastest frame, at any budget, is under a third of theirs."""
        return self.theirs.frame_ms >= 3.0 * self.cheapest_ours.frame_ms


def _equal_accuracy(rows: list[Row]) -> tuple[list[Comparison], int, int]:
    """The equal-accuracy comparisons; how many the other method never reaches IOU_EQUAL in (not
    compared); how many scenes extrusion mapping itself does not (skipped)."""
    comparisons: list[Comparison] = []
    never = skipped = 0
    for scene in _scenes(rows):
        # The one-read frame does the same work whatever the step budget, so its medians from every
        # budget's round-robin are pooled: one bound per scene, less at the mercy of noise.
        timed = [r.one_read_ms for r in scene if r.one_read_ms]
        one_read = statistics.median(timed) if timed else None
        fastest: dict[str, Row | None] = {
            technique: min(
                (r for r in scene if r.technique == technique and r.iou >= IOU_EQUAL),
                key=lambda r: r.frame_ms,
                default=None,
            )
            for technique in TECHNIQUES
        }
        ours = fastest["extrusion"]
        if ours is None:
            skipped += 1
            continue
        cheapest = min((r for r in scene if r.technique == "extrusion"), key=lambda r: r.frame_ms)
        for technique in ("relief", "pom", "cone", "relaxed-cone"):
            theirs = fastest[technique]
            if theirs is None:
                never += 1
            else:
                comparisons.append(Comparison(ours, theirs, cheapest, one_read))
    return comparisons, never, skipped


def _misses(comparisons: list[Comparison]) -> list[str]:
    """Where 3x at equal accuracy is missed, and what stands in its way, one row each."""
    missed = [c for c in comparisons if c.ratio < 3.0]
    if not missed:
        return []
    by_budget = [c for c in missed if c.fastest_under_a_third]
    # Medians of a few frames each: within 10% of 3x, which side a comparison falls on is noise.
    close = sum(2.7 <= c.theirs.frame_ms / c.cheapest_ours.frame_ms < 3.3 for c in missed)
    lines = [
        "### Where 3x at equal accuracy is missed",
        "",
        f"{len(missed)} comparisons. In {len(missed) - len(by_budget)} of them even extrusion mapping's fastest "
        "frame in the scene, at any of the step budgets and whatever its accuracy, is over a third of the other "
        "method's frame: none of the budgets gives 3x there, and what costs is the per-pixel work that the budget "
        "does not shrink. "
        + (
            f"In {len(by_budget)} the budget decides: extrusion mapping's cheaper budgets are under a third of the "
            "other's frame but fall short of the accuracy, so a march that converged in fewer steps could meet 3x. "
            if by_budget
            else "None is decided by the budget. "
        )
        + f"In {close} the other's frame is within 10% of 3x extrusion mapping's fastest, where timing noise decides.",
        "",
        "| screen | map | angle | other (steps) | other ms | extrusion steps | extrusion ms | ratio "
        "| extrusion's fastest ms (steps, IoU) | other / fastest | one read ms | 3x leaves (one-read frames) |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for c in missed:
        fastest = c.cheapest_ours
        one_read = "–" if not c.one_read_ms else f"{c.one_read_ms:.2f}"
        leaves = "–" if not c.one_read_ms else f"{c.theirs.frame_ms / 3.0 / c.one_read_ms:.2f}"
        lines.append(
            f"| {c.ours.screen} | {c.ours.shape} {c.ours.map_size}² | {c.ours.angle:g} | "
            f"{c.theirs.technique} ({c.theirs.steps}) | {c.theirs.frame_ms:.2f} | {c.ours.steps} | "
            f"{c.ours.frame_ms:.2f} | {c.ratio:.2f}x | {fastest.frame_ms:.2f} ({fastest.steps}, {fastest.iou:.4f}) | "
            f"{c.theirs.frame_ms / fastest.frame_ms:.2f}x | {one_read} | {leaves} |"
        )
    lines += [
        "",
        "The last column is the other method's frame over 3, in one-read frames (the plane drawn and lit and the",
        "map read once per pixel): the whole frame an extrusion march would have to fit in for 3x, where reading",
        "the map once already takes 1.",
        "",
    ]
    return lines


def _targets(
    rows: list[Row], comparisons: tuple[list[Comparison], int, int], quick: bool, seconds: float, interrupted: bool
) -> list[str]:
    """The report's verdict on each of the issue's targets; comparisons: _equal_accuracy(rows)."""
    lines = []
    at_30 = [r for r in rows if r.technique == "extrusion" and r.steps == 30]
    paper_config = [r for r in at_30 if r.screen == "1024x768" and r.map_size == 512] or at_30
    speedups = [relief.frame_ms / r.frame_ms for r in paper_config if (relief := _find(rows, r, "relief"))]
    if speedups:
        worst = min(speedups)
        lines.append(
            "- At 30 steps extrusion mapping at least 1.5x faster than relief mapping "
            "(paper: 1.48x at 1024x768, 512²): "
            f"**{'met' if worst >= 1.5 else 'missed'}**, {worst:.2f}x to {max(speedups):.2f}x "
            f"over {len(speedups)} scenes ({paper_config[0].screen}, {paper_config[0].map_size}²)."
        )
    paired, never, skipped = comparisons
    equal = [c.ratio for c in paired]
    ceilings, reachable, march_ratios = [], [], []
    for c in paired:
        if c.one_read_ms:
            # No technique's frame is shorter than the one-read frame.
            ceilings.append(c.theirs.frame_ms / c.one_read_ms)
            if ceilings[-1] >= 3.0:
                reachable.append(c.ratio)
        if c.theirs.floor_ms and c.ours.floor_ms:
            own_march = c.ours.frame_ms - c.ours.floor_ms
            # A difference of two medians: below a tenth of the floor it is mostly noise.
            if own_march > 0.1 * c.ours.floor_ms:
                march_ratios.append((c.theirs.frame_ms - c.theirs.floor_ms) / own_march)
    if equal or never:
        verdict = "met" if equal and min(equal) >= 3.0 else ("missed" if equal else "not measurable")
        spread = f"{min(equal):.2f}x to {max(equal):.2f}x (median {statistics.median(equal):.2f}x)" if equal else "–"
        lines.append(
            f"- At equal accuracy (IoU >= {IOU_EQUAL}) extrusion mapping at least 3x faster than relief, POM and "
            f"cone step mapping: **{verdict}** over the {len(equal)} scene comparisons where both reach it: {spread}. "
            f"In {never} more the other method never reaches it within {max(r.steps for r in rows)} steps (not "
            f"counted); in {skipped} scenes extrusion mapping itself does not (skipped)."
        )
    if ceilings:
        out_of_reach = sum(c < 3.0 for c in ceilings)
        ours_rows = [r for r in rows if r.technique == "extrusion" and r.floor_ms and r.one_read_ms]
        floors = [r.floor_ms / r.frame_ms for r in ours_rows]
        reads = [r.one_read_ms / r.frame_ms for r in ours_rows]
        met = [m for m in reachable if m >= 3.0]
        borderline = sum(2.7 <= c < 3.3 for c in ceilings)
        # The bound's own check: a frame measured under it would disprove it (or show noise).
        under = sum(r.frame_ms < r.one_read_ms for r in rows if r.one_read_ms)
        lines.append(
            "  - What no technique can change: every frame draws and lights the plane (the floor: the same "
            f"program with the march compiled out; median {statistics.median(floors):.0%} of extrusion mapping's "
            "frame) and reads the map at least once per pixel, where the view ray enters it (the one-read frame: "
            f"shaders/bench/one_read.frag, nothing more; median {statistics.median(reads):.0%}), both timed in the "
            "same "
            f"round-robin (pooled over the step budgets, per scene). In {out_of_reach} of these {len(ceilings)} "
            f"comparisons the other method's frame is under 3x the one-read frame (down to {min(ceilings):.2f}x), "
            f"so no technique, however it marched, could be 3x faster there; in {borderline} that ratio lies "
            f"within 10% of 3x, where timing noise decides. {under} of {len(rows)} frames measured shorter than the "
            "one-read frame timed beside them."
        )
        if reachable:
            lines.append(
                f"  - In the {len(reachable)} comparisons where 3x is possible at all, extrusion mapping is 3x faster "
                f"in {len(met)}: {min(reachable):.2f}x to {max(reachable):.2f}x "
                f"(median {statistics.median(reachable):.2f}x)."
            )
    if march_ratios:
        lines.append(
            "  - The march's own cost (frame time less the floor) at equal accuracy: extrusion mapping "
            f"{min(march_ratios):.2f}x to {max(march_ratios):.2f}x cheaper (median "
            f"{statistics.median(march_ratios):.2f}x; at least 3x in {sum(m >= 3.0 for m in march_ratios)} of "
            f"{len(march_ratios)}; comparisons where extrusion mapping's march measured under a tenth of the "
            "floor are left out as noise)."
        )
    matched = []
    for scene_rows in _scenes(rows):
        for technique in ("relief", "pom", "cone", "relaxed-cone"):
            theirs = [r for r in scene_rows if r.technique == technique]
            if not theirs:
                continue
            best = max(theirs, key=lambda r: (r.iou, -r.frame_ms))
            ours = [r.frame_ms for r in scene_rows if r.technique == "extrusion" and r.iou >= best.iou]
            if ours:
                matched.append(best.frame_ms / min(ours))
    if matched:
        lines.append(
            "- And at each other method's own best accuracy (its best IoU over the budgets): extrusion mapping "
            f"reaches it {statistics.median(matched):.1f}x faster (median; {min(matched):.1f}x to "
            f"{max(matched):.1f}x over {len(matched)} comparisons)."
        )
    limit = 60 if quick else 600
    lines.append(
        f"- A {'quick' if quick else 'full'} run within {limit} s on 2 cores: "
        + (f"**{'met' if seconds <= limit else 'missed'}**, " if not interrupted else "not known (interrupted), ")
        + f"{seconds:.0f} s on {os.cpu_count()} cores."
    )
    return lines


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else "docs", quick="--quick" in sys.argv)
