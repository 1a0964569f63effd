"""``extrutool bench SUITE``: what accuracy costs in time, written as reports (Markdown, JSON, plots)."""

from __future__ import annotations

import argparse
import sys

#: Suite name -> its module in extrutool.bench (each has ``run(folder, quick=, log=)``).
SUITES = {
    "bake": "bake_bench",
    "batch": "batch_bench",
    "effects": "effects_bench",
    "goldens": "goldens_bench",
    "render": "render_bench",
    "startup": "startup_bench",
    "unwrap": "unwrap_bench",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "suite",
        choices=tuple(SUITES),
        help="bake: distance methods, stages, accuracy (the paper's Table 1); batch: `extrutool batch` on warm "
        "workers against separate commands, over 1 and 2 workers and a Dask LocalCluster, and its memory; "
        "effects: the renderer's frame time with each effect on; goldens: which image metric tells a "
        "regression from rasteriser noise; render: every technique's accuracy against "
        "time (the paper's Table 2); startup: how long `extrutool --help` and `extrutool validate` take to start; "
        "unwrap: xatlas unwrapping time and atlas quality",
    )
    parser.add_argument("--quick", action="store_true", help="a small subset, for a quick look or a test")
    parser.add_argument(
        "--out", default="docs", metavar="DIR", help="folder for the report and plot (default %(default)s)"
    )


def run(args: argparse.Namespace) -> None:
    import importlib

    from extrutool.core.fileio import output_folder

    folder = output_folder(args.out, "bench")
    suite = importlib.import_module(f"extrutool.bench.{SUITES[args.suite]}")
    report = suite.run(folder, quick=args.quick, log=lambda line: print(line, file=sys.stderr))
    print(f"wrote {report}")
