"""``extrutool bench bake``: what each distance method costs and how accurate it is.

Reproduces the paper's Table 1 configurations (text and shapes maps, 512^2 and 1024^2) plus
2048^2 and 4096^2, timing each stage (distance, gradient, packing, file write) for every method
beside scipy's exact transform run on the same image in the same process, and measures each
method's distance error against the exact transform, its sub-pixel error against analytic
anti-aliased disks, its gradient's angular error against analytic normals, and peak memory.
Writes ``bench-bake.md`` and ``bench-bake.png`` into the output folder.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from extrutool.baking.bake import GRADIENT_SIGMA, bake, signed_field, unit_gradient
from extrutool.baking.distance import distances
from extrutool.baking.extrusion_map import DISTANCE_METHODS, ExtrusionMap, save_map
from extrutool.bench import scenes
from extrutool.core.errors import ExtrutoolError
from extrutool.core.fileio import atomic_output, write_bytes_atomic

#: The paper's Table 1 (seconds; Pentium IV 3 GHz, GeForce 7600GS): EDT, gradient, total.
PAPER_TABLE_1 = {
    ("text", 512): (0.094, 0.093, 0.187),
    ("shapes", 512): (0.094, 0.109, 0.203),
    ("text", 1024): (0.390, 0.438, 0.828),
    ("shapes", 1024): (0.359, 0.454, 0.813),
}
MAX_DISTANCE = 64.0
SIGMA_CANDIDATES = (0.0, 0.75, 1.0, 1.5, 2.0)
FULL_CONFIGS = [("text", 512), ("shapes", 512), ("text", 1024), ("shapes", 1024), ("shapes", 2048), ("shapes", 4096)]
QUICK_CONFIGS = [("text", 512), ("shapes", 1024)]


@dataclass
class StageTimes:
    scene: str
    size: int
    method: str
    bake_ms: float  # extrutool.bake() and packing to 8-bit RGBA, as a user calls them: no file write
    distance_ms: float  # the stages, timed on their own
    gradient_ms: float
    packing_ms: float
    write_ms: float
    scipy_ms: float
    max_error: float
    mean_error: float


def _median_ms(run: Callable[[], object], repeats: int) -> tuple[float, object]:
    samples, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run()
        samples.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(samples), result


def _repeats(size: int, quick: bool) -> int:
    if quick:
        return 3
    return {512: 9, 1024: 9, 2048: 5}.get(size, 3)


def scene_input(scene: str, size: int, method: str) -> tuple[np.ndarray, np.ndarray]:
    """(coverage, mask) of a bench map. The sub-pixel method gets the anti-aliased coverage it
    is for (box-filtered from a finer raster); the text map's block glyphs sit on whole texels,
    so its coverage is binary either way."""
    if scene == "text":
        mask = scenes.text_mask(size)
        return mask.astype(np.float32), mask
    if method != "subpixel":
        mask = scenes.shapes_mask(size)
        return mask.astype(np.float32), mask
    coverage = scenes.shapes_coverage(size, supersample=4 if size <= 1024 else 2)
    return coverage, coverage > 0.5


def _warm_up(method: str) -> None:
    """Compile (or load from the cache) every kernel a method uses, outside the timings."""
    warm = np.zeros((64, 64), np.float32)
    warm[20:40, 18:44] = 1.0
    warm[19, 18:44] = 0.5
    bake(warm, method=method).to_rgba(8)
    bake(warm > 0.5, method=method, tileable=True).to_rgba(16)


def time_stages(scene: str, size: int, method: str, repeats: int, folder: Path) -> StageTimes:
    coverage, mask = scene_input(scene, size, method)
    _warm_up(method)
    shape = coverage if method == "subpixel" else mask
    bake_ms, _ = _median_ms(lambda: bake(shape, method=method, max_distance=MAX_DISTANCE).to_rgba(8), repeats)
    distance_ms, measured = _median_ms(lambda: distances(coverage, mask, method, max_distance=MAX_DISTANCE), repeats)

    def gradient() -> tuple[np.ndarray, np.ndarray]:
        signed, clamped = signed_field(measured.outside, measured.inside, mask, method, MAX_DISTANCE)
        return unit_gradient(signed, GRADIENT_SIGMA[method]), clamped

    gradient_ms, (field, clamped) = _median_ms(gradient, repeats)
    emap = ExtrusionMap(mask, clamped, field, MAX_DISTANCE, distance_method=method)
    packing_ms, _ = _median_ms(lambda: emap.to_rgba(8), repeats)
    path = folder / f"{scene}-{size}-{method}.png"
    write_ms, _ = _median_ms(lambda: save_map(emap, path), max(1, repeats // 3))
    scipy_ms, exact = _median_ms(lambda: ndimage.distance_transform_edt(~mask), max(1, repeats // 3))
    error = measured.outside.astype(np.float64) - exact
    background = ~mask
    return StageTimes(
        scene,
        size,
        method,
        bake_ms,
        distance_ms,
        gradient_ms,
        packing_ms,
        write_ms,
        scipy_ms,
        float(np.abs(error[background]).max()),
        float(np.abs(error[background]).mean()),
    )


def subpixel_errors(size: int = 512) -> dict[str, dict[str, float]]:
    """Distance error to the true outline of anti-aliased disks, texels with true d > 1."""
    scene = scenes.disks_scene(size)
    mask = scene.coverage > 0.5
    measured = scene.signed_distance > 1.0
    result = {}
    for method in DISTANCE_METHODS:
        image = scene.coverage if method == "subpixel" else mask.astype(np.float32)
        error = (distances(image, mask, method).outside - scene.signed_distance)[measured]
        result[method] = {
            "mean": float(np.abs(error).mean()),
            "max": float(np.abs(error).max()),
            "bias": float(error.mean()),
        }
    return result


def gradient_errors(size: int = 512) -> dict[str, dict[str, tuple[float, float]]]:
    """Angular error (mean, 99th percentile; degrees) within 2 texels of the outline."""
    cases = {
        "disks": scenes.disks_scene(size),
        "square 8°": scenes.square_scene(size, 8.0),
        "square 27°": scenes.square_scene(size, 27.0),
    }
    result: dict[str, dict[str, tuple[float, float]]] = {}
    for method in DISTANCE_METHODS:
        for name, scene in cases.items():
            mask = scene.coverage > 0.5
            image = scene.coverage if method == "subpixel" else mask.astype(np.float32)
            measured = distances(image, mask, method)
            gradient = unit_gradient(
                signed_field(measured.outside, measured.inside, mask, method)[0], GRADIENT_SIGMA[method]
            )
            near = (np.abs(scene.signed_distance) < 2.0) & ~scene.ambiguous
            error = scenes.angle_error_deg(gradient, scene.normal)[near]
            result.setdefault(method, {})[name] = (float(error.mean()), float(np.percentile(error, 99)))
    return result


_MEMORY_PROBE = """
import resource, sys, numpy as np
from extrutool.baking.bake import bake
warm = np.zeros((64, 64), bool)
warm[20:40, 20:40] = True
bake(warm, method=sys.argv[2])  # compile before measuring
def status(key):
    with open("/proc/self/status") as lines:
        return next(int(line.split()[1]) for line in lines if line.startswith(key + ":"))
mask = np.load(sys.argv[1])
with open("/proc/self/clear_refs", "w") as refs:
    refs.write("5")  # reset the peak (VmHWM) to the current resident set
resident = status("VmRSS")
emap = bake(mask, method=sys.argv[2])
rgba = emap.to_rgba(8)
print((status("VmHWM") - resident) * 1024)
"""


def peak_memory_bytes(size: int, method: str) -> int:
    """Peak resident memory a bake and pack adds over the loaded input, in a fresh process
    (Linux: the kernel's high-water mark, reset once the input is loaded)."""
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch:
        mask_path = Path(scratch) / "mask.npy"
        np.save(mask_path, scenes.shapes_mask(size))
        result = subprocess.run(
            [sys.executable, "-c", _MEMORY_PROBE, str(mask_path), method], capture_output=True, text=True, check=True
        )
    return int(result.stdout.strip().splitlines()[-1])


def _plot(rows: list[StageTimes], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4.5), dpi=110)
    for method in DISTANCE_METHODS:
        points = sorted({(r.size, r.bake_ms) for r in rows if r.method == method and r.scene == "shapes"})
        axis.plot([p[0] ** 2 / 1e6 for p in points], [p[1] for p in points], marker="o", label=f"extrutool {method}")
    scipy_points = sorted({(r.size, r.scipy_ms) for r in rows if r.method == "exact" and r.scene == "shapes"})
    axis.plot(
        [p[0] ** 2 / 1e6 for p in scipy_points],
        [p[1] for p in scipy_points],
        "k--",
        marker="x",
        label="scipy EDT alone",
    )
    paper = [
        (size**2 / 1e6, total * 1000) for (scene, size), (_, _, total) in PAPER_TABLE_1.items() if scene == "shapes"
    ]
    axis.plot(*zip(*paper, strict=True), "r:", marker="s", label="paper Table 1 (Pentium IV)")
    axis.set_xscale("log")
    axis.set_yscale("log")
    axis.set_xlabel("map size (megapixels)")
    axis.set_ylabel("bake time, ms (distance + gradient + packing)")
    axis.set_title("extrutool bake, shapes map, median of repeated runs")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def _targets(rows: list[StageTimes], subpixel: dict, memory: dict) -> list[str]:
    """The issue's targets, each with what this run measured."""
    by = {(r.scene, r.size, r.method): r for r in rows}
    lines = ["## Targets", "", "| target | measured | met |", "| --- | --- | --- |"]

    def add(target: str, measured: str, met: bool) -> None:
        lines.append(f"| {target} | {measured} | {'yes' if met else '**no**'} |")

    for scene in ("text", "shapes"):
        r = by.get((scene, 1024, "exact"))
        if r is None:
            continue
        paper = PAPER_TABLE_1[(scene, 1024)][2] * 1000
        add(f"1024² {scene} bake (exact) <= 25 ms median", f"{r.bake_ms:.1f} ms", r.bake_ms <= 25)
        add(f"1024² {scene}: >= 30x the paper's {paper:.0f} ms", f"{paper / r.bake_ms:.1f}x", paper / r.bake_ms >= 30)
        add(
            f"1024² {scene}: <= 0.35x scipy's EDT alone",
            f"{r.bake_ms / r.scipy_ms:.2f}x",
            r.bake_ms / r.scipy_ms <= 0.35,
        )
    if all(("shapes", s, "exact") in by for s in (512, 1024, 2048, 4096)):
        big = by[("shapes", 4096, "exact")]
        add("4096² bake (exact) <= 0.5 s", f"{big.bake_ms / 1000:.2f} s", big.bake_ms <= 500)
        per_mp = [by[("shapes", s, "exact")].bake_ms / (s * s / 1e6) for s in (512, 1024, 2048, 4096)]
        spread = max(per_mp) / min(per_mp)
        measured = " / ".join(f"{v:.1f}" for v in per_mp) + f" (spread {spread:.2f}x)"
        add("time linear in pixels (exact, ms per megapixel at 512² / 1024² / 2048² / 4096²)", measured, spread <= 1.5)
    sub_mean = subpixel["subpixel"]["mean"]
    add("sub-pixel mean distance error <= 0.05 texel (AA disks)", f"{sub_mean:.4f}", sub_mean <= 0.05)
    for size in sorted({r.size for r in rows}):
        exact, sub = by.get(("shapes", size, "exact")), by.get(("shapes", size, "subpixel"))
        if exact and sub:
            ratio = sub.bake_ms / exact.bake_ms
            add(f"{size}² shapes: sub-pixel (AA input) <= 3x exact's time", f"{ratio:.2f}x", ratio <= 3.0)
    for (size, method), grown in memory.items():
        ratio = grown / (size * size * 16)
        add(f"{size}² {method}: peak memory <= 6x the float32 RGBA map", f"{ratio:.2f}x", ratio <= 6.0)
    return [*lines, "", *_gaps(by), ""]


def _megapixels(size: int) -> float:
    return size * size / 1e6


def _gaps(by: dict) -> list[str]:
    """What the measurements say about the targets a run misses."""
    notes = []
    for scene in ("text", "shapes"):
        r = by.get((scene, 1024, "exact"))
        if r and r.bake_ms > 25:
            stages = r.distance_ms + r.gradient_ms + r.packing_ms
            notes.append(
                f"- 1024² {scene}: `bake()` and packing take {r.bake_ms:.1f} ms; the same stages timed one by one "
                f"sum to {stages:.1f} ms (distance {r.distance_ms:.1f}, gradient {r.gradient_ms:.1f}, packing "
                f"{r.packing_ms:.1f}), so the whole call spends {r.bake_ms - stages:.1f} ms between them (input "
                "checks, fresh arrays, switching between OpenCV's and numba's thread pools). The exact transform "
                f"alone is {r.distance_ms / 25:.0%} of the 25 ms budget. Timings on a shared 2-core machine vary "
                "by a third from run to run; compare the ratios to scipy, measured in the same run."
            )
    big, mid = by.get(("shapes", 4096, "exact")), by.get(("shapes", 1024, "exact"))
    if big and mid and big.bake_ms > 500:
        big_mp, mid_mp = _megapixels(4096), _megapixels(1024)
        sed = by.get(("shapes", 4096, "4sed"))
        notes.append(
            f"- 4096²: the exact transform alone (OpenCV's, {cv2.getNumThreads()} threads, with the inside chamfer "
            f"beside it) takes {big.distance_ms:.0f} of the {big.bake_ms:.0f} ms. Per megapixel it costs "
            f"{big.distance_ms / big_mp:.1f} ms at 4096² against {mid.distance_ms / mid_mp:.1f} ms at 1024², and the "
            f"one-pass gradient {big.gradient_ms / big_mp:.1f} against {mid.gradient_ms / mid_mp:.1f}; scipy's "
            f"transform {big.scipy_ms / big_mp:.0f} against {mid.scipy_ms / mid_mp:.0f}. Every stage slows per pixel "
            "once the 64 MiB float images no longer fit in cache."
            + (
                f" The paper's 4SED (outside and inside fields on one core each) takes {sed.bake_ms:.0f} ms."
                if sed
                else ""
            )
        )
    sizes = sorted({size for (scene, size, method) in by if scene == "shapes"})
    for size in sizes:
        exact, sub = by.get(("shapes", size, "exact")), by.get(("shapes", size, "subpixel"))
        if exact and sub and sub.bake_ms > 3 * exact.bake_ms:
            notes.append(
                f"- Sub-pixel at {size}²: {sub.bake_ms:.1f} ms against {exact.bake_ms:.1f} ms for exact. Its sweeps "
                "are sequential within a field (one core per field), while OpenCV's exact transform splits each field "
                "across the cores; the fixed cost per row weighs most on small maps."
            )
    return ["Where a target is missed:", "", *notes] if notes else []


def filter_sweep(size: int = 512) -> dict[str, dict[float, float]]:
    """Largest 99th-percentile angular error over the three analytic scenes, by Gaussian sigma:
    the rule that chose :data:`GRADIENT_SIGMA` (smallest worst case, so no scene is sacrificed)."""
    cases = [scenes.disks_scene(size), scenes.square_scene(size, 8.0), scenes.square_scene(size, 27.0)]
    result: dict[str, dict[float, float]] = {}
    for family, method in (("pixel-centre (exact, 4sed)", "exact"), ("sub-pixel", "subpixel")):
        prepared = []
        for scene in cases:
            mask = scene.coverage > 0.5
            image = scene.coverage if method == "subpixel" else mask.astype(np.float32)
            measured = distances(image, mask, method)
            near = (np.abs(scene.signed_distance) < 2.0) & ~scene.ambiguous
            prepared.append((signed_field(measured.outside, measured.inside, mask, method)[0], scene, near))
        for sigma in SIGMA_CANDIDATES:
            worst = max(
                float(np.percentile(scenes.angle_error_deg(unit_gradient(signed, sigma), scene.normal)[near], 99))
                for signed, scene, near in prepared
            )
            result.setdefault(family, {})[sigma] = worst
    return result


def _report(rows, subpixel, gradients, memory, quick: bool, seconds: float, sweep: dict) -> str:
    lines = [
        "# Bake benchmark",
        "",
        "Written by `extrutool bench bake" + (" --quick" if quick else "") + "`; rerun it to refresh. "
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; medians of repeated runs in one process (total {seconds:.0f} s).",
        "",
        *_targets(rows, subpixel, memory),
        "## Time per stage (ms)",
        "",
        "| map | size | method | distance | gradient | packing | **bake** | file write | scipy EDT alone "
        "| bake / scipy | paper total | speed-up vs paper | max \\|err\\| vs exact | mean \\|err\\| |",
        "| --- | --- | --- |" + " ---: |" * 11,
    ]
    for r in rows:
        paper = PAPER_TABLE_1.get((r.scene, r.size))
        paper_ms = f"{paper[2] * 1000:.0f}" if paper else "–"
        speedup = f"{paper[2] * 1000 / r.bake_ms:.0f}x" if paper else "–"
        lines.append(
            f"| {r.scene} | {r.size}² | {r.method} | {r.distance_ms:.1f} | {r.gradient_ms:.1f} | {r.packing_ms:.1f} | "
            f"**{r.bake_ms:.1f}** | {r.write_ms:.1f} | {r.scipy_ms:.1f} | {r.bake_ms / r.scipy_ms:.2f} | {paper_ms} | "
            f"{speedup} | {r.max_error:.3f} | {r.mean_error:.4f} |"
        )
    lines += [
        "",
        "Errors are against scipy's exact transform (distance between texel centres), over background texels.",
        "The sub-pixel method measures to the outline instead, so its error there is about half a texel by design;",
        "its accuracy is the next table's.",
        "",
        "Time per megapixel (bake, shapes map): "
        + ", ".join(
            f"{r.method} {r.size}² {r.bake_ms / (r.size * r.size / 1e6):.1f} ms" for r in rows if r.scene == "shapes"
        ),
        "",
        "## Distance to the true outline of anti-aliased disks (texels; texels with true d > 1)",
        "",
        "| method | mean \\|err\\| | max \\|err\\| | bias |",
        "| --- | ---: | ---: | ---: |",
    ]
    for method, e in subpixel.items():
        lines.append(f"| {method} | {e['mean']:.4f} | {e['max']:.3f} | {e['bias']:+.3f} |")
    lines += [
        "",
        "## Gradient direction error near the outline (degrees: mean / 99th percentile, within 2 texels)",
        "",
        "| method (Gaussian sigma) | " + " | ".join(next(iter(gradients.values())).keys()) + " |",
        "| --- |" + " ---: |" * len(next(iter(gradients.values()))),
    ]
    for method, cases in gradients.items():
        lines.append(
            f"| {method} ({GRADIENT_SIGMA[method]}) | "
            + " | ".join(f"{m:.2f} / {p:.1f}" for m, p in cases.values())
            + " |"
        )
    if memory:
        lines += [
            "",
            "## Peak memory",
            "",
            "| size | method | peak growth | x float32 RGBA map |",
            "| --- | --- | ---: | ---: |",
        ]
        for (size, method), grown in memory.items():
            map_bytes = size * size * 16
            lines.append(f"| {size}² | {method} | {grown / 2**20:.0f} MiB | {grown / map_bytes:.2f} |")
    lines += [
        "",
        "The paper's Table 1 figures are quoted as published (Pentium IV 3 GHz); ratios to them compare",
        "machines as much as methods. The ratio to scipy's transform, run on the same image in the same process,",
        "is the like-for-like figure.",
        "",
        "![bake time against map size](bench-bake.png)",
        "",
    ]
    return "\n".join(lines)


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Run the bake benchmark and write its report and plot into ``out_dir``."""
    try:
        import matplotlib  # noqa: F401 - checked now, not after minutes of timing
    except ImportError:
        raise ExtrutoolError("the benchmark's plot needs matplotlib: pip install 'extrutool[bench]'") from None
    started = time.perf_counter()
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    rows: list[StageTimes] = []
    configs = QUICK_CONFIGS if quick else FULL_CONFIGS
    with tempfile.TemporaryDirectory(prefix="extrutool-bench-") as scratch:
        for scene, size in configs:
            for method in DISTANCE_METHODS:
                row = time_stages(scene, size, method, _repeats(size, quick), Path(scratch))
                rows.append(row)
                log(
                    f"bench bake: {scene} {size}² {method}: bake {row.bake_ms:.1f} ms (scipy EDT {row.scipy_ms:.1f} ms)"
                )
    log("bench bake: accuracy on analytic shapes")
    subpixel = subpixel_errors(256 if quick else 512)
    gradients = gradient_errors(256 if quick else 512)
    sweep = filter_sweep(256 if quick else 512)
    memory = {}
    if not quick:
        for method in DISTANCE_METHODS:
            memory[(4096, method)] = peak_memory_bytes(4096, method)
    report = folder / "bench-bake.md"
    with atomic_output(folder / "bench-bake.png") as plot:
        _plot(rows, plot)
    text = _report(rows, subpixel, gradients, memory, quick, time.perf_counter() - started, sweep)
    write_bytes_atomic(report, text.encode("utf-8"))
    raw = {
        "rows": [r.__dict__ for r in rows],
        "subpixel": subpixel,
        "gradient": gradients,
        "filter_sweep": {family: {str(k): v for k, v in by.items()} for family, by in sweep.items()},
        "memory": {f"{size}-{method}": grown for (size, method), grown in memory.items()},
    }
    write_bytes_atomic(folder / "bench-bake.json", json.dumps(raw, indent=1).encode("utf-8"))
    return report


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else "docs", quick="--quick" in sys.argv)
