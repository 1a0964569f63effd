"""``extrutool bench goldens``: which image metric tells a real regression from rasteriser noise.

The paper's figure scenes (:func:`extrutool.demo.demo.figure_scenes`) rendered as goldens on llvmpipe,
then three renders of each that a golden test must judge: the same scene on Mesa's softpipe (an
independent software rasteriser: harmless noise, which must pass), the camera turned by one
degree round its target, and every extrusion 2% deeper (regressions, which must fail). For each,
the figures of the candidate metrics (mean FLIP, the share of visibly different pixels, SSIM)
and the verdict of the default tolerance, at two golden sizes with what each costs in time.
Writes ``bench-goldens.md`` and ``bench-goldens.json``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from extrutool.core.errors import ExtrutoolError
from extrutool.core.fileio import write_bytes_atomic
from extrutool.demo.demo import FIGURE_CAMERA, figure_scenes
from extrutool.render.preview import preview_views
from extrutool.testing.goldens import TOLERANCES, compare

SIZES = ((256, 256), (512, 512))
TURN_DEG = 1.0
DEPTH_SCALE = 1.02
PERTURBATIONS = ("softpipe", f"turned {TURN_DEG:g} deg", f"depth +{DEPTH_SCALE - 1:.0%}")


def render_figures(
    size: tuple[int, int],
    *,
    depth_scale: float = 1.0,
    turn_deg: float = 0.0,
    names: tuple[str, ...] | None = None,
    scenes: dict | None = None,
) -> dict[str, np.ndarray]:
    """Each figure scene (``scenes``, or built here) rendered for the figure camera (optionally
    turned), by name."""
    camera = FIGURE_CAMERA.turned(turn_deg) if turn_deg else FIGURE_CAMERA
    scenes = scenes if scenes is not None else figure_scenes(depth_scale=depth_scale)
    renders = {}
    for name, scene in scenes.items():
        if names is None or name in names:
            renders[name] = preview_views(scene.asset, {"figure": camera}, size=size, **scene.options)["figure"]
    return renders


def softpipe_renders(size: tuple[int, int], names: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """The same renders from Mesa's softpipe, in a child process (the driver is chosen when the
    process opens its GL context)."""
    with tempfile.TemporaryDirectory(prefix="extrutool-softpipe-") as folder:
        out = Path(folder) / "renders.npz"
        script = (
            "import sys, numpy as np\n"
            "from extrutool.render.context import renderer_name\n"
            "from extrutool.bench.goldens_bench import render_figures\n"
            "name = renderer_name()\n"
            "if 'softpipe' not in name: sys.exit('softpipe was asked for, the context is ' + name)\n"
            f"np.savez({str(out)!r}, **render_figures({tuple(size)!r}, names={names!r}))\n"
        )
        env = {**os.environ, "GALLIUM_DRIVER": "softpipe", "LIBGL_ALWAYS_SOFTWARE": "1"}
        result = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            last = (result.stderr.strip().splitlines() or ["no output"])[-1]
            raise ExtrutoolError(f"rendering on softpipe failed: {last}")
        with np.load(out) as data:
            return {name: data[name] for name in data.files}


def _ssim(expected: np.ndarray, actual: np.ndarray) -> float:
    from skimage.metrics import structural_similarity

    a, b = expected.astype(np.float32) / 255.0, actual.astype(np.float32) / 255.0
    return float(structural_similarity(a, b, channel_axis=-1, data_range=1.0))


def measure(size: tuple[int, int]) -> tuple[list[dict], dict[str, float]]:
    """Rows of (scene, perturbation, metrics, verdict), and the seconds each step took."""
    scenes = figure_scenes()
    render_figures(size, scenes=scenes)  # compiles every program once
    started = time.perf_counter()
    goldens = render_figures(size, scenes=scenes)
    render_s = (time.perf_counter() - started) / len(goldens)  # loading and rendering one view
    others = {
        PERTURBATIONS[0]: softpipe_renders(size),
        PERTURBATIONS[1]: render_figures(size, turn_deg=TURN_DEG),
        PERTURBATIONS[2]: render_figures(size, depth_scale=DEPTH_SCALE),
    }
    rows, compare_s = [], []
    default = TOLERANCES["default"]
    for perturbation, renders in others.items():
        for name, golden in goldens.items():
            started = time.perf_counter()
            comparison = compare(golden, renders[name])
            compare_s.append(time.perf_counter() - started)
            rows.append(
                {
                    "size": f"{size[0]}x{size[1]}",
                    "scene": name,
                    "perturbation": perturbation,
                    "mean_flip": comparison.mean_flip,
                    "visible_fraction": comparison.visible_fraction,
                    "ssim": _ssim(golden, renders[name]),
                    "changed_pixels": float(np.any(golden != renders[name], axis=-1).mean()),
                    "passes_default": comparison.passes(default),
                }
            )
    return rows, {"render_s": render_s, "compare_s": statistics.median(compare_s)}


def run(out_dir: str | os.PathLike[str] = "docs", *, quick: bool = False, log: Callable[[str], None] = print) -> Path:
    """Measure every size (``quick``: the smallest only) and write the report."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rows: list[dict] = []
    costs: dict[str, dict[str, float]] = {}
    for size in SIZES[:1] if quick else SIZES:
        log(f"bench goldens: {size[0]}x{size[1]}")
        measured, cost = measure(size)
        rows += measured
        costs[f"{size[0]}x{size[1]}"] = cost
    report = folder / "bench-goldens.md"
    write_bytes_atomic(report, _report(rows, costs, time.perf_counter() - started).encode("utf-8"))
    raw = {"rows": rows, "costs": costs}
    write_bytes_atomic(folder / "bench-goldens.json", json.dumps(raw, indent=1).encode("utf-8"))
    return report


def _separation(rows: list[dict], size: str) -> list[str]:
    noise = [r for r in rows if r["size"] == size and r["perturbation"] == PERTURBATIONS[0]]
    changes = [r for r in rows if r["size"] == size and r["perturbation"] != PERTURBATIONS[0]]
    lines = []
    for label, key, higher_is_different in (
        ("mean FLIP", "mean_flip", True),
        ("visibly different pixels", "visible_fraction", True),
        ("1 - SSIM", "ssim", False),
        ("changed pixels (any difference)", "changed_pixels", True),
    ):

        def value(r: dict, key: str = key, higher: bool = higher_is_different) -> float:
            return r[key] if higher else 1.0 - r[key]

        worst_noise = max(value(r) for r in noise)
        least_change = min(value(r) for r in changes)
        ratio = f"{least_change / worst_noise:.1f}x" if worst_noise > 0 else "no noise at all"
        lines.append(f"| {label} | {worst_noise:.2e} | {least_change:.2e} | {ratio} |")
    return lines


def _report(rows: list[dict], costs: dict[str, dict[str, float]], seconds: float) -> str:
    from extrutool.render.context import renderer_name

    default = TOLERANCES["default"]
    noise_ok = all(r["passes_default"] for r in rows if r["perturbation"] == PERTURBATIONS[0])
    caught = [r for r in rows if r["perturbation"] != PERTURBATIONS[0]]
    lines = [
        "# Golden renders: which metric tells a regression from rasteriser noise",
        "",
        f"Written by `extrutool bench goldens`; rerun it to refresh. Goldens rendered by {renderer_name()}; "
        f"total {seconds:.0f} s.",
        "",
        "Every figure scene (`figure_scenes`: three depths, the iterations view, outward widths, the",
        "other techniques) rendered as a golden, then judged against: the same scene rendered by Mesa's softpipe,",
        f"an independent software rasteriser (noise: must pass); the camera turned {TURN_DEG:g} degree round its",
        f"target; every extrusion {DEPTH_SCALE - 1:.0%} deeper (regressions: must fail).",
        "",
        "## Verdicts of the default tolerance",
        "",
        f"- Default tolerance: {default.describe()} (a pixel is visibly different when its FLIP error is "
        "above 0.1 or the surface covers it in one render only).",
        f"- Rasteriser noise passes: **{'yes' if noise_ok else 'no'}** "
        f"({sum(r['passes_default'] for r in rows if r['perturbation'] == PERTURBATIONS[0])} of "
        f"{sum(r['perturbation'] == PERTURBATIONS[0] for r in rows)}).",
        f"- Regressions caught: **{sum(not r['passes_default'] for r in caught)} of {len(caught)}**.",
        "",
        "## How far apart noise and regressions lie, per metric",
        "",
    ]
    for size in costs:
        lines += [
            f"{size}: the largest noise against the smallest regression over all scenes.",
            "",
            "| metric | worst noise | least regression | separation |",
            "| --- | ---: | ---: | ---: |",
            *_separation(rows, size),
            "",
        ]
    lines += [
        "## What a golden check costs",
        "",
        "| golden size | render per view (s) | FLIP comparison per view (s) |",
        "| --- | ---: | ---: |",
        *[f"| {size} | {c['render_s']:.3f} | {c['compare_s']:.3f} |" for size, c in costs.items()],
        "",
        "## All comparisons",
        "",
        "| size | scene | against | mean FLIP | visibly different | SSIM | changed pixels | default verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['size']} | {r['scene']} | {r['perturbation']} | {r['mean_flip']:.5f} | "
            f"{r['visible_fraction']:.4%} | {r['ssim']:.5f} | {r['changed_pixels']:.4%} | "
            f"{'pass' if r['passes_default'] else 'fail'} |"
        )
    lines.append("")
    return "\n".join(lines)
