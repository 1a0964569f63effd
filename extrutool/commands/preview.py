"""``extrutool preview``: a glTF asset in, a headless render (RGBA PNG) out: one view, or several."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from extrutool.commands import arguments
from extrutool.core.camera import MAX_ORBIT_VIEWS
from extrutool.core.errors import UsageError
from extrutool.render.features import DEBUG_VIEWS, MAX_LIGHTS, MAX_REFINE_STEPS, TECHNIQUES, WALL_NORMALS
from extrutool.render.options import RenderOptions

_view_count = arguments.bounded(int, lambda v: 1 <= v <= MAX_ORBIT_VIEWS, f"must be between 1 and {MAX_ORBIT_VIEWS}")
_refine_steps = arguments.bounded(
    int, lambda v: 0 <= v <= MAX_REFINE_STEPS, f"must be between 0 and {MAX_REFINE_STEPS}"
)


def _default(name: str):
    return arguments.field_default(RenderOptions, name)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    arguments.add_limit_arguments(parser)
    parser.add_argument("asset", metavar="ASSET", help=".glb or .gltf asset")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.png", help="image to write")
    parser.add_argument(
        "--size",
        type=arguments.size,
        default=_default("size"),
        metavar="WxH",
        help=f"image size (default {arguments.size_text(_default('size'))})",
    )
    parser.add_argument(
        "--eye", type=arguments.vector, metavar="X,Y,Z", help="camera position (default: frames the asset)"
    )
    parser.add_argument(
        "--target", type=arguments.vector, metavar="X,Y,Z", help="point looked at (default: the asset's centre)"
    )
    up = _default("up")
    parser.add_argument(
        "--up",
        type=arguments.direction,
        default=up,
        metavar="X,Y,Z",
        help=f"up direction (default {','.join(f'{c:g}' for c in up)})",
    )
    parser.add_argument(
        "--fov",
        type=arguments.positive,
        default=_default("fov_deg"),
        metavar="DEG",
        help="vertical field of view (default %(default)s)",
    )
    parser.add_argument(
        "--light",
        type=arguments.direction,
        action="append",
        metavar="X,Y,Z",
        help=f"direction towards a light; repeat for up to {MAX_LIGHTS} lights "
        "(default: over the viewer's left shoulder)",
    )
    parser.add_argument(
        "--debug",
        choices=tuple(DEBUG_VIEWS),
        help="draw a debug view instead of the shading: iterations (march steps as a heat map), normals, "
        "depth (0 on the polygon, 1 at the extrusion depth), uv",
    )
    views = parser.add_mutually_exclusive_group()
    views.add_argument(
        "--orbit", type=_view_count, metavar="N", help="N views round the asset (OUT-orbit-000.png, ...)"
    )
    views.add_argument(
        "--cameras", metavar="FILE.json", help='named views: {"front": {"eye": [x,y,z], "target": [x,y,z]}, ...}'
    )
    parser.add_argument("--sheet", action="store_true", help="with --orbit or --cameras: one contact sheet at OUT.png")
    parser.add_argument(
        "--shadows", action="store_true", help="self-shadowing: walls the extrusion hides from a light are unlit"
    )
    parser.add_argument(
        "--technique",
        choices=tuple(TECHNIQUES),
        default=_default("technique"),
        help="march with extrusion mapping (default) or, for comparison, relief mapping, parallax occlusion "
        "mapping (pom), cone step mapping (cone) or relaxed cone stepping, reading the shape as a height field",
    )
    parser.add_argument(
        "--wall-normals",
        choices=WALL_NORMALS,
        default=_default("wall_normals"),
        help="where wall normals come from: the stored gradient read again, filtered, at the hit (bilinear, "
        "default: smooth along curved walls) or the texel the march met the wall in (texel: one read fewer per "
        "pixel, shading constant across each texel's stretch of wall)",
    )
    parser.add_argument(
        "--refine",
        type=_refine_steps,
        default=_default("refine_steps"),
        metavar="N",
        help=f"bisection steps refining each hit, 0 to {MAX_REFINE_STEPS} (default %(default)s; 0: none)",
    )
    parser.add_argument(
        "--max-steps",
        type=arguments.steps,
        default=_default("max_steps"),
        metavar="N",
        help="march step budget for this preview, overriding the asset's own (default: each material's maxSteps)",
    )
    parser.add_argument(
        "--stats",
        action="store_true",
        help="print JSON: covered pixels, mean and max march iterations per covered pixel (view march), "
        "mean shadow-march iterations, frame time",
    )


def run(args: argparse.Namespace) -> None:
    from extrutool.core.fileio import check_output_path

    output = check_output_path(args.output, args.asset)
    arguments.require_suffix(output, (".png",))
    several = args.orbit is not None or args.cameras is not None
    if several and (args.stats or args.eye is not None or args.target is not None):
        raise UsageError("--orbit and --cameras choose the views themselves: drop --eye, --target and --stats")
    if args.sheet and not several:
        raise UsageError("--sheet goes with --orbit or --cameras")
    options = RenderOptions(  # checks every value: a bad one is a one-line usage error
        size=args.size,
        eye=args.eye,
        target=args.target,
        up=args.up,
        fov_deg=args.fov,
        light=None if args.light is None else tuple(args.light),
        debug=args.debug,
        shadows=args.shadows,
        refine_steps=args.refine,
        technique=args.technique,
        wall_normals=args.wall_normals,
        max_steps=args.max_steps,
    )
    if several:
        _views(args, options, output)
        return
    from extrutool.core.images import write_image
    from extrutool.render.preview import preview, preview_stats

    if args.stats:
        measured = preview_stats(args.asset, options)
        write_image(measured.image, output)
        print(json.dumps({"image": str(output), **measured.as_dict()}))
    else:
        write_image(preview(args.asset, options), output)


def _views(args: argparse.Namespace, options: RenderOptions, output: Path) -> None:
    """Several views in one call: one image per view (OUT-NAME.png), or one contact sheet."""
    from extrutool.core.camera import load_cameras
    from extrutool.core.images import write_image
    from extrutool.render.preview import contact_sheet, preview_views

    cameras = load_cameras(args.cameras) if args.cameras is not None else None
    views = preview_views(args.asset, cameras, orbit=args.orbit, options=options)
    if args.sheet:
        write_image(contact_sheet(views), output)
        print(f"wrote {output} ({len(views)} views)")
        return
    for name, image in views.items():
        write_image(image, output.with_name(f"{output.stem}-{name}{output.suffix}"))
    print(f"wrote {len(views)} views: {output.stem}-{{{','.join(views)}}}{output.suffix}")
