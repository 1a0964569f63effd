"""``extrutool apply``: an extrusion map and a mesh in, an extruded glTF 2.0 binary out."""

from __future__ import annotations

import argparse

from extrutool.commands import arguments
from extrutool.core.errors import UsageError
from extrutool.core.march import DEFAULT_MAX_STEPS
from extrutool.gltf.extras import CHART_MODES, DEFAULT_BASE_COLOR, DEFAULT_CHARTS, ExtrusionMaterial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    arguments.add_limit_arguments(parser)
    parser.add_argument("mesh", metavar="MESH", help="mesh with UVs (or --unwrap): .glb, .gltf, .obj, .ply or .stl")
    parser.add_argument("-m", "--map", required=True, metavar="MAP", help="extrusion map from 'extrutool bake'")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.glb", help="asset to write")
    parser.add_argument(
        "--depth", type=arguments.positive, required=True, metavar="D", help="extrusion depth in scene units (metres)"
    )
    tiles = field_default("tiles")
    parser.add_argument(
        "--tiles",
        type=arguments.tiles,
        default=tiles,
        metavar="U,V",
        help=f"map repetitions over the UV square (default {tiles[0]:g},{tiles[1]:g})",
    )
    parser.add_argument(
        "--outward",
        type=arguments.non_negative,
        default=field_default("outward"),
        metavar="E",
        help="outward extrusion (paper 4.3): walls at E texels from the shape, convex corners rounded "
        "(default %(default)g)",
    )
    parser.add_argument(
        "--max-steps",
        type=arguments.steps,
        default=DEFAULT_MAX_STEPS,
        metavar="N",
        help="march step budget (default %(default)s)",
    )
    parser.add_argument(
        "--material",
        action="append",
        metavar="NAME",
        help="extrude only the material with this name; repeat for several (default: every material); "
        "with an atlas map, NAME=TILE gives the material its tile",
    )
    parser.add_argument(
        "--uv-set",
        type=arguments.count,
        default=field_default("tex_coord"),
        metavar="N",
        help="TEXCOORD set the map uses (default %(default)s)",
    )
    parser.add_argument(
        "--unwrap", action="store_true", help="unwrap with xatlas first and use the atlas as the UV set"
    )
    parser.add_argument(
        "--floor",
        action="store_true",
        help="a floor at the extrusion depth where rays meet no shape: the shapes stand on it (emboss; a map "
        "baked with --invert engraves), and plain viewers see the whole surface",
    )
    parser.add_argument(
        "--charts",
        choices=CHART_MODES,
        default=DEFAULT_CHARTS,
        help="chart maps, which keep the march inside each UV chart of an unwrapped atlas: auto (where the UV "
        "set is an atlas of non-overlapping charts), on (required) or off; default: %(default)s",
    )
    parser.add_argument(
        "--no-normal-map",
        action="store_true",
        help="no fallback normal map (and no TANGENT added): plain viewers show the shape mask alone",
    )
    arguments.add_unwrap_arguments(parser)
    parser.add_argument(
        "--double-sided",
        action="store_true",
        help="draw back faces too (glTF doubleSided), each side with its own extrusion into the surface",
    )
    color = DEFAULT_BASE_COLOR[:3]
    parser.add_argument(
        "--color",
        type=arguments.color,
        default=color,
        metavar="R,G,B",
        help=f"base colour, components in [0, 1] (default {','.join(f'{c:g}' for c in color)})",
    )


def field_default(name: str):
    """A material field's default: what apply() gives a material the flag does not set."""
    return arguments.field_default(ExtrusionMaterial, name)


def material_targets(values: list[str] | None) -> list[str] | dict[str, str] | None:
    """--material NAME (repeatable), or NAME=TILE for an atlas; not both kinds."""
    if not values:
        return None
    pairs = [value.partition("=") for value in values]
    if all(sep for _, sep, _ in pairs):
        return {name: tile for name, _, tile in pairs}
    if any(sep for _, sep, _ in pairs):
        raise UsageError("give every --material as NAME, or every one as NAME=TILE (atlas maps)")
    return values


def run(args: argparse.Namespace) -> None:
    from extrutool.core.fileio import check_output_path
    from extrutool.extrude.apply import apply, save_asset

    output = check_output_path(args.output, args.mesh, args.map)
    arguments.require_suffix(output, (".glb",))
    asset = apply(
        args.mesh,
        args.map,
        depth=args.depth,
        tiles=args.tiles,
        max_steps=args.max_steps,
        double_sided=args.double_sided,
        outward=args.outward,
        base_color=(*args.color, *DEFAULT_BASE_COLOR[3:]),  # the flag sets the colour, not its opacity
        materials=material_targets(args.material),
        uv_set=args.uv_set,
        unwrap=arguments.unwrap_options(args) if args.unwrap else None,
        normal_map=not args.no_normal_map,
        floor=args.floor,
        charts=args.charts,
    )
    save_asset(asset, output)
