"""``extrutool bake``: shape images in, an extrusion map (or an atlas of several) out."""

from __future__ import annotations

import argparse

from extrutool.baking.atlas import DEFAULT_ATLAS_PADDING
from extrutool.baking.bake import DEFAULT_MAX_DISTANCE, DEFAULT_THRESHOLD
from extrutool.baking.extrusion_map import DISTANCE_METHODS, PNG_BITS, bits_for_path
from extrutool.commands import arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    arguments.add_limit_arguments(parser)
    parser.add_argument(
        "shape",
        metavar="SHAPE",
        nargs="+",
        help="shape image (PNG, JPEG, TIFF, EXR); white or opaque is shape. Several: one atlas of their maps, "
        "tiles named by file name",
    )
    parser.add_argument(
        "--atlas-padding",
        type=arguments.count,
        default=DEFAULT_ATLAS_PADDING,
        metavar="N",
        help="with several shapes: texels of edge repeated round each tile (default %(default)s)",
    )
    parser.add_argument("-o", "--output", required=True, metavar="MAP", help="map to write: .png (8 or 16 bit) or .exr")
    parser.add_argument(
        "--threshold",
        type=arguments.fraction,
        default=DEFAULT_THRESHOLD,
        help="shape above this level (default %(default)s)",
    )
    parser.add_argument(
        "--max-distance",
        type=arguments.positive,
        default=DEFAULT_MAX_DISTANCE,
        metavar="PX",
        help="distance in texels that the B channel's 1.0 stands for (default %(default)s)",
    )
    png_default = bits_for_path("map.png", None)
    parser.add_argument("--bits", type=int, choices=PNG_BITS, help=f"PNG bits per channel (default {png_default})")
    parser.add_argument(
        "--edt",
        choices=("auto", *DISTANCE_METHODS),
        help="distance method: exact (default for binary input), subpixel (default for anti-aliased "
        "grey edges), 4sed (the paper's Danielsson transform, for comparison)",
    )
    parser.add_argument("--tileable", action="store_true", help="periodic distances: the map tiles without a seam")
    parser.add_argument(
        "--invert",
        action="store_true",
        help="bake the shape's complement: on a floor (apply --floor) the shapes are engraved, not embossed",
    )


def run(args: argparse.Namespace) -> None:
    from extrutool.baking.atlas import bake_atlas, save_atlas
    from extrutool.baking.bake import bake
    from extrutool.baking.extrusion_map import save_map
    from extrutool.core.fileio import check_output_path

    output = check_output_path(args.output, *args.shape)
    bits = bits_for_path(output, args.bits)
    options = {
        "threshold": args.threshold,
        "max_distance": args.max_distance,
        "tileable": args.tileable,
        "invert": args.invert,
    }
    if args.edt is not None:
        options["method"] = args.edt
    if len(args.shape) == 1:
        save_map(bake(args.shape[0], **options), output, bits)
        return
    atlas = bake_atlas(args.shape, padding=args.atlas_padding, **options)
    save_atlas(atlas, output, bits)
    print(f"wrote {output}: {atlas.size[0]}x{atlas.size[1]} atlas of {', '.join(atlas.maps)}")
