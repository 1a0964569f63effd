"""``extrutool demo``: the whole pipeline (bake, apply, preview) on the built-in assets."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", default="extrutool-demo", metavar="DIR", help="folder to write into (default %(default)s)"
    )
    parser.add_argument(
        "--figures",
        action="store_true",
        help="also the paper's Figures 1, 3 and 4 (figure-1.png: the map and three depths; figure-3.png: "
        "iterations; figure-4.png: outward extrusion)",
    )


def run(args: argparse.Namespace) -> None:
    from extrutool.core.fileio import output_folder
    from extrutool.demo.demo import run_demo

    folder = output_folder(args.out, "demo")
    outputs = run_demo(folder)
    print(f"wrote {outputs.extrusion_map}, {outputs.asset} and {outputs.preview}")
    if args.figures:
        from extrutool.demo.demo import run_figures

        print("wrote " + ", ".join(str(path) for path in run_figures(folder)))
