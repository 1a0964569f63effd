"""The ``extrutool`` command: a thin layer over the library, whose defaults it shows.

Errors a user can fix print one line, ``extrutool: error: FILE: problem``, and exit with
status 2 (bad usage) or 1 (bad input), with no traceback and no output file left behind.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from . import __version__
from .atlas import DEFAULT_ATLAS_PADDING
from .bake import DEFAULT_MAX_DISTANCE, DEFAULT_THRESHOLD
from .camera import DEFAULT_FOV_DEG, DEFAULT_UP
from .errors import ExtrutoolError, ExtrutoolWarning, UsageError
from .extrusion_map import DISTANCE_METHODS
from .fileio import check_output_path, output_folder
from .images import MAX_IMAGE_SIDE
from .limits import DEFAULT_LIMITS, MIB, limits_in_effect
from .material import DEFAULT_BASE_COLOR, DEFAULT_MAX_STEPS, MAX_STEPS_LIMIT
from .preview import DEFAULT_SIZE
from .render import DEBUG_VIEWS, DEFAULT_REFINE_STEPS, DEFAULT_WALL_NORMALS, MAX_REFINE_STEPS, TECHNIQUES, WALL_NORMALS


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"extrutool: error: {message} (see '{self.prog} --help')\n")


def _floats(text: str, count: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"invalid {what} {text!r}: expected {count} comma-separated numbers")
    return values


def _vector(text: str) -> tuple[float, float, float]:
    return _floats(text, 3, "vector X,Y,Z")  # type: ignore[return-value]


def _direction(text: str) -> tuple[float, float, float]:
    values = _vector(text)
    if not any(values):
        raise argparse.ArgumentTypeError(f"invalid direction {text!r}: it must not be zero")
    return values


def _color(text: str) -> tuple[float, float, float]:
    values = _floats(text, 3, "colour R,G,B")
    if not all(0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"invalid colour {text!r}: each component must be in [0, 1]")
    return values  # type: ignore[return-value]


def _tiles(text: str) -> tuple[float, float]:
    values = _floats(text, 2, "tiles U,V")
    if min(values) <= 0:
        raise argparse.ArgumentTypeError(f"invalid tiles {text!r}: both counts must be positive")
    return values  # type: ignore[return-value]


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid size {text!r}: expected WIDTHxHEIGHT, e.g. 512x512") from None
    if not (1 <= width <= MAX_IMAGE_SIDE and 1 <= height <= MAX_IMAGE_SIDE):
        raise argparse.ArgumentTypeError(f"invalid size {text!r}: each side must be 1 to {MAX_IMAGE_SIDE} pixels")
    return width, height


def _bounded(
    convert: Callable[[str], float], valid: Callable[[float], bool], requirement: str
) -> Callable[[str], float]:
    """An argparse type: ``convert`` the text, then insist on ``valid``."""

    def parse(text: str) -> float:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid value {text!r}") from None
        if not valid(value):
            raise argparse.ArgumentTypeError(f"{requirement}, got {text!r}")
        return value

    return parse


_positive = _bounded(float, lambda v: math.isfinite(v) and v > 0, "must be a positive number")
_non_negative = _bounded(float, lambda v: math.isfinite(v) and v >= 0, "must be zero or a positive number")
_steps = _bounded(int, lambda v: 1 <= v <= MAX_STEPS_LIMIT, f"must be between 1 and {MAX_STEPS_LIMIT}")
_fraction = _bounded(float, lambda v: 0.0 <= v < 1.0, "must be in [0, 1)")


_view_count = _bounded(int, lambda v: 1 <= v <= 360, "must be between 1 and 360")
_refine_steps = _bounded(int, lambda v: 0 <= v <= MAX_REFINE_STEPS, f"must be between 0 and {MAX_REFINE_STEPS}")


def _require_suffix(path: Path, suffixes: tuple[str, ...]) -> None:
    if path.suffix.lower() not in suffixes:
        raise UsageError(f"output must be a {' or '.join(suffixes)} file", path)


def _run_bake(args: argparse.Namespace) -> None:
    from .bake import bake
    from .extrusion_map import bits_for_path, save_map

    output = check_output_path(args.output, *args.shape)
    bits = bits_for_path(output, args.bits)
    options = {"threshold": args.threshold, "max_distance": args.max_distance, "method": args.edt}
    if len(args.shape) == 1:
        save_map(bake(args.shape[0], **options, tileable=args.tileable), output, bits)
        return
    from .atlas import pack_atlas, save_atlas

    names = [Path(shape).stem for shape in args.shape]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise UsageError(f"atlas tiles are named by file: {', '.join(repeated)} given twice")
    if args.tileable:
        raise UsageError("--tileable goes with one shape: an atlas tile cannot repeat")
    maps = {name: bake(shape, **options) for name, shape in zip(names, args.shape, strict=True)}
    atlas = pack_atlas(maps, args.atlas_padding)
    save_atlas(atlas, output, bits)
    print(f"wrote {output}: {atlas.size[0]}x{atlas.size[1]} atlas of {', '.join(names)}")


def _unwrap_options(args: argparse.Namespace):
    from .unwrap import UnwrapOptions

    return UnwrapOptions(
        resolution=args.resolution,
        padding=args.padding,
        texels_per_unit=args.texels_per_unit,
        replace=getattr(args, "replace_uvs", False),
        time_limit_s=args.time_limit,
    ).checked()


def _run_unwrap(args: argparse.Namespace) -> None:
    from .document import load_document
    from .unwrap import unwrap_document

    output = check_output_path(args.output, args.mesh)
    _require_suffix(output, (".glb",))
    options = _unwrap_options(args)
    document = load_document(args.mesh)
    done = unwrap_document(document, options)
    document.save(output)
    for primitive in done:
        print(
            f"{primitive.name}: {primitive.triangles} triangles, {primitive.charts} charts, "
            f"{primitive.vertices_before} -> {primitive.vertices_after} vertices, {primitive.uv_set}, "
            f"{primitive.seconds:.2f} s"
        )
    print(f"wrote {output}")


class _Failed(ExtrutoolError):
    """A check that found problems (already printed): exit 1, no further message."""

    exit_status = 1


def _run_validate(args: argparse.Namespace) -> None:
    from .validate import validate

    report = validate(args.asset)
    if args.json:
        fields = {key: value for key, value in report.__dict__.items() if key != "path"}
        print(json.dumps({"path": str(report.path), "ok": report.ok, **fields}))
    else:
        for message in report.messages:
            severity = ("error", "warning", "info", "hint")[message["severity"]]
            where = message.get("pointer", "?")
            print(f"{report.path}: {severity}: {message['code']} at {where}: {message['message']}")
        if report.schema_problem:
            print(f"{report.path}: error: extrutool: {report.schema_problem}")
        schema = "ok" if report.schema_problem is None else "FAILED"
        print(
            f"{report.path}: {report.errors} errors, {report.warnings} warnings, {report.infos} infos, "
            f"{report.hints} hints (Khronos glTF-Validator); extrutool schema {schema}, "
            f"{report.extrusion_materials} extruded primitive(s)"
        )
    if not report.ok:
        raise _Failed("")


def _material_targets(values: list[str] | None) -> list[str] | dict[str, str] | None:
    """--material NAME (repeatable), or NAME=TILE for an atlas; not both kinds."""
    if not values:
        return None
    pairs = [value.partition("=") for value in values]
    if all(sep for _, sep, _ in pairs):
        return {name: tile for name, _, tile in pairs}
    if any(sep for _, sep, _ in pairs):
        raise UsageError("give every --material as NAME, or every one as NAME=TILE (atlas maps)")
    return values


def _run_apply(args: argparse.Namespace) -> None:
    from .apply import apply, save_asset

    output = check_output_path(args.output, args.mesh, args.map)
    _require_suffix(output, (".glb",))
    color = (*args.color, 1.0)
    save_asset(
        apply(
            args.mesh,
            args.map,
            depth=args.depth,
            tiles=args.tiles,
            max_steps=args.max_steps,
            double_sided=args.double_sided,
            outward=args.outward,
            base_color=color,
            materials=_material_targets(args.material),
            uv_set=args.uv_set,
            unwrap=_unwrap_options(args) if args.unwrap else None,
            normal_map=not args.no_normal_map,
        ),
        output,
    )


def _run_preview(args: argparse.Namespace) -> None:
    from .images import write_image
    from .preview import preview, preview_stats

    output = check_output_path(args.output, args.asset)
    _require_suffix(output, (".png",))
    if Path(args.asset).suffix.lower() not in (".glb", ".gltf"):
        raise UsageError(
            "preview renders glTF: give a .glb or .gltf file (make one with 'extrutool apply')", args.asset
        )
    if args.orbit is not None or args.cameras is not None:
        _run_views(args, output)
        return
    if args.sheet:
        raise UsageError("--sheet goes with --orbit or --cameras")
    view = {"size": args.size, "eye": args.eye, "target": args.target, "up": args.up, "fov_deg": args.fov}
    options = {**view, **_effects(args)}  # the camera checks itself
    if args.stats:
        measured = preview_stats(args.asset, **options)
        pixels = measured.image
    else:
        pixels = preview(args.asset, **options)
    write_image(pixels, output)
    if args.stats:
        print(json.dumps({"image": str(output), **measured.as_dict()}))


def _effects(args: argparse.Namespace) -> dict:
    return {
        "light": args.light,
        "debug": args.debug,
        "shadows": args.shadows,
        "refine_steps": args.refine,
        "technique": args.technique,
        "wall_normals": args.wall_normals,
    }


def _run_views(args: argparse.Namespace, output: Path) -> None:
    """Several views in one call: one image per view (OUT-NAME.png), or one contact sheet."""
    from .camera import load_cameras
    from .images import write_image
    from .preview import contact_sheet, preview_views

    if args.stats or args.eye is not None or args.target is not None:
        raise UsageError("--orbit and --cameras choose the views themselves: drop --eye, --target and --stats")
    cameras = load_cameras(args.cameras) if args.cameras is not None else None
    views = preview_views(
        args.asset,
        cameras,
        orbit=args.orbit,
        size=args.size,
        up=args.up,
        fov_deg=args.fov,
        **_effects(args),
    )
    if args.sheet:
        write_image(contact_sheet(views), output)
        print(f"wrote {output} ({len(views)} views)")
        return
    for name, image in views.items():
        write_image(image, output.with_name(f"{output.stem}-{name}{output.suffix}"))
    print(f"wrote {len(views)} views: {output.stem}-{{{','.join(views)}}}{output.suffix}")


def _run_bench(args: argparse.Namespace) -> None:
    from .bench import bake_bench, effects_bench, goldens_bench, render_bench, unwrap_bench

    folder = output_folder(args.out, "bench")
    suites = {
        "bake": bake_bench,
        "effects": effects_bench,
        "goldens": goldens_bench,
        "render": render_bench,
        "unwrap": unwrap_bench,
    }
    suite = suites[args.suite]
    report = suite.run(folder, quick=args.quick, log=lambda line: print(line, file=sys.stderr))
    print(f"wrote {report}")


def _run_demo(args: argparse.Namespace) -> None:
    from .demo import run_demo

    folder = output_folder(args.out, "demo")
    outputs = run_demo(folder)
    print(f"wrote {outputs.extrusion_map}, {outputs.asset} and {outputs.preview}")
    if args.figures:
        from .demo import run_figures

        print("wrote " + ", ".join(str(path) for path in run_figures(folder)))


_uv_set = _bounded(int, lambda v: 0 <= v <= 7, "must be between 0 and 7")
_resolution = _bounded(int, lambda v: 1 <= v <= 16384, "must be between 1 and 16384")
_padding = _bounded(int, lambda v: 0 <= v <= 4096, "must be between 0 and 4096")


_limit_value = _bounded(int, lambda v: v >= 1, "must be a positive integer")
#: Limit flags: (flag, Limits field, scale from the flag's unit to the field's, help).
_LIMIT_FLAGS = (
    ("--max-image-pixels", "image_pixels", 1, "pixels of one decoded image (width x height)"),
    ("--max-image-mb", "image_bytes", MIB, "MiB of one decoded image (as 32-bit floats)"),
    ("--max-data-uri-mb", "data_uri_bytes", MIB, "MiB of one base64 data URI, decoded"),
    ("--max-triangles", "triangles", 1, "triangles of one asset"),
    ("--max-file-mb", "file_bytes", MIB, "MiB of one input file (an asset, or a buffer or image beside it)"),
    ("--max-gltf-objects", "gltf_objects", 1, "JSON objects and arrays of one glTF document"),
)


def _limit_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "input limits", "what an input may make extrutool allocate, checked before it does (untrusted assets)"
    )
    for flag, field, scale, what in _LIMIT_FLAGS:
        default = getattr(DEFAULT_LIMITS, field) // scale
        group.add_argument(flag, type=_limit_value, default=None, metavar="N", help=f"{what} (default {default:,})")


def _limits_from(args: argparse.Namespace) -> dict[str, int]:
    return {
        field: value * scale
        for flag, field, scale, _ in _LIMIT_FLAGS
        if (value := getattr(args, flag.lstrip("-").replace("-", "_"), None)) is not None
    }


def _unwrap_arguments(parser: argparse.ArgumentParser) -> None:
    from .unwrap import DEFAULT_PADDING, DEFAULT_RESOLUTION, DEFAULT_TIME_LIMIT_S

    group = parser.add_argument_group("unwrapping (xatlas)")
    group.add_argument(
        "--resolution",
        type=_resolution,
        default=DEFAULT_RESOLUTION,
        metavar="N",
        help="atlas texels per side (default %(default)s)",
    )
    group.add_argument(
        "--padding",
        type=_padding,
        default=DEFAULT_PADDING,
        metavar="N",
        help="texels between charts (default %(default)s)",
    )
    group.add_argument(
        "--texels-per-unit",
        type=_non_negative,
        default=0.0,
        metavar="T",
        help="texel density per scene unit (default 0: fill the resolution)",
    )
    group.add_argument(
        "--time-limit",
        type=_positive,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="S",
        help="stop xatlas after this many seconds (default %(default)s)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="extrutool", description="Per-pixel extrusion mapping: bake, apply, preview.")
    parser.add_argument("--version", action="version", version=f"extrutool {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    def command(name: str, help_text: str, run: Callable[[argparse.Namespace], None]) -> argparse.ArgumentParser:
        sub = commands.add_parser(name, help=help_text, description=help_text)
        sub.set_defaults(run=run)
        if name in ("bake", "unwrap", "validate", "apply", "preview"):  # the commands that read inputs
            _limit_arguments(sub)
        return sub

    bake = command("bake", "Bake a shape image into an RGBA extrusion map (shape, distance, gradient).", _run_bake)
    bake.add_argument(
        "shape",
        metavar="SHAPE",
        nargs="+",
        help="shape image (PNG, JPEG, TIFF, EXR); white or opaque is shape. Several: one atlas of their maps, "
        "tiles named by file name",
    )
    bake.add_argument(
        "--atlas-padding",
        type=_padding,
        default=DEFAULT_ATLAS_PADDING,
        metavar="N",
        help="with several shapes: texels of edge repeated round each tile (default %(default)s)",
    )
    bake.add_argument("-o", "--output", required=True, metavar="MAP", help="map to write: .png (8 or 16 bit) or .exr")
    bake.add_argument(
        "--threshold", type=_fraction, default=DEFAULT_THRESHOLD, help="shape above this level (default %(default)s)"
    )
    bake.add_argument(
        "--max-distance",
        type=_positive,
        default=DEFAULT_MAX_DISTANCE,
        metavar="PX",
        help="distance in texels that the B channel's 1.0 stands for (default %(default)s)",
    )
    bake.add_argument("--bits", type=int, choices=(8, 16), help="PNG bits per channel (default 8)")
    bake.add_argument(
        "--edt",
        choices=("auto", *DISTANCE_METHODS),
        default="auto",
        help="distance method: exact (default for binary input), subpixel (default for anti-aliased "
        "grey edges), 4sed (the paper's Danielsson transform, for comparison)",
    )
    bake.add_argument("--tileable", action="store_true", help="periodic distances: the map tiles without a seam")

    unwrap = command(
        "unwrap", "UV-unwrap a mesh with xatlas (charts and packing) and write glTF 2.0 binary.", _run_unwrap
    )
    unwrap.add_argument("mesh", metavar="MESH", help="mesh: .glb, .gltf, .obj, .ply or .stl")
    unwrap.add_argument("-o", "--output", required=True, metavar="OUT.glb", help="asset to write")
    _unwrap_arguments(unwrap)
    unwrap.add_argument(
        "--replace-uvs", action="store_true", help="write the atlas as TEXCOORD_0 instead of adding a UV set"
    )

    validate = command(
        "validate", "Check an asset: the Khronos glTF-Validator and extrutool's material schema.", _run_validate
    )
    validate.add_argument("asset", metavar="ASSET", help=".glb or .gltf asset")
    validate.add_argument("--json", action="store_true", help="print the report as one JSON line")

    apply = command("apply", "Apply an extrusion map to a mesh with UVs and write glTF 2.0 binary.", _run_apply)
    apply.add_argument("mesh", metavar="MESH", help="mesh with UVs (or --unwrap): .glb, .gltf, .obj, .ply or .stl")
    apply.add_argument("-m", "--map", required=True, metavar="MAP", help="extrusion map from 'extrutool bake'")
    apply.add_argument("-o", "--output", required=True, metavar="OUT.glb", help="asset to write")
    apply.add_argument(
        "--depth", type=_positive, required=True, metavar="D", help="extrusion depth in scene units (metres)"
    )
    apply.add_argument(
        "--tiles",
        type=_tiles,
        default=(1.0, 1.0),
        metavar="U,V",
        help="map repetitions over the UV square (default 1,1)",
    )
    apply.add_argument(
        "--outward",
        type=_non_negative,
        default=0.0,
        metavar="E",
        help="outward extrusion (paper 4.3): walls at E texels from the shape, convex corners rounded (default 0)",
    )
    apply.add_argument(
        "--max-steps",
        type=_steps,
        default=DEFAULT_MAX_STEPS,
        metavar="N",
        help="march step budget (default %(default)s)",
    )
    apply.add_argument(
        "--material",
        action="append",
        metavar="NAME",
        help="extrude only the material with this name; repeat for several (default: every material); "
        "with an atlas map, NAME=TILE gives the material its tile",
    )
    apply.add_argument(
        "--uv-set", type=_uv_set, default=0, metavar="N", help="TEXCOORD set the map uses (default %(default)s)"
    )
    apply.add_argument("--unwrap", action="store_true", help="unwrap with xatlas first and use the atlas as the UV set")
    apply.add_argument(
        "--no-normal-map",
        action="store_true",
        help="no fallback normal map (and no TANGENT added): plain viewers show the shape mask alone",
    )
    _unwrap_arguments(apply)
    apply.add_argument(
        "--double-sided",
        action="store_true",
        help="draw back faces too (glTF doubleSided), each side with its own extrusion into the surface",
    )
    apply.add_argument(
        "--color",
        type=_color,
        default=DEFAULT_BASE_COLOR[:3],
        metavar="R,G,B",
        help=f"base colour, components in [0, 1] (default {','.join(f'{c:g}' for c in DEFAULT_BASE_COLOR[:3])})",
    )

    preview = command("preview", "Render a glTF asset headless (EGL) to an RGBA PNG.", _run_preview)
    preview.add_argument("asset", metavar="ASSET", help=".glb or .gltf asset")
    preview.add_argument("-o", "--output", required=True, metavar="OUT.png", help="image to write")
    preview.add_argument(
        "--size",
        type=_size,
        default=DEFAULT_SIZE,
        metavar="WxH",
        help=f"image size (default {DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]})",
    )
    preview.add_argument("--eye", type=_vector, metavar="X,Y,Z", help="camera position (default: frames the asset)")
    preview.add_argument(
        "--target", type=_vector, metavar="X,Y,Z", help="point looked at (default: the asset's centre)"
    )
    preview.add_argument(
        "--up", type=_direction, default=DEFAULT_UP, metavar="X,Y,Z", help="up direction (default 0,1,0)"
    )
    preview.add_argument(
        "--fov",
        type=_positive,
        default=DEFAULT_FOV_DEG,
        metavar="DEG",
        help="vertical field of view (default %(default)s)",
    )
    preview.add_argument(
        "--light",
        type=_direction,
        action="append",
        metavar="X,Y,Z",
        help="direction towards a light; repeat for up to 8 lights (default: over the viewer's left shoulder)",
    )
    preview.add_argument(
        "--debug",
        choices=tuple(DEBUG_VIEWS),
        help="draw a debug view instead of the shading: iterations (march steps as a heat map), normals, "
        "depth (0 on the polygon, 1 at the extrusion depth), uv",
    )
    views = preview.add_mutually_exclusive_group()
    views.add_argument(
        "--orbit", type=_view_count, metavar="N", help="N views round the asset (OUT-orbit-000.png, ...)"
    )
    views.add_argument(
        "--cameras", metavar="FILE.json", help='named views: {"front": {"eye": [x,y,z], "target": [x,y,z]}, ...}'
    )
    preview.add_argument("--sheet", action="store_true", help="with --orbit or --cameras: one contact sheet at OUT.png")
    preview.add_argument(
        "--shadows", action="store_true", help="self-shadowing: walls the extrusion hides from a light are unlit"
    )
    preview.add_argument(
        "--technique",
        choices=tuple(TECHNIQUES),
        default="extrusion",
        help="march with extrusion mapping (default) or, for comparison, relief mapping, parallax occlusion "
        "mapping (pom), cone step mapping (cone) or relaxed cone stepping, reading the shape as a height field",
    )
    preview.add_argument(
        "--wall-normals",
        choices=WALL_NORMALS,
        default=DEFAULT_WALL_NORMALS,
        help="where wall normals come from: the stored gradient read again, filtered, at the hit (bilinear, "
        "default: smooth along curved walls) or the texel the march met the wall in (texel: one read fewer per "
        "pixel, shading constant across each texel's stretch of wall)",
    )
    preview.add_argument(
        "--refine",
        type=_refine_steps,
        default=DEFAULT_REFINE_STEPS,
        metavar="N",
        help=f"bisection steps refining each hit, 0 to {MAX_REFINE_STEPS} (default %(default)s; 0: none)",
    )
    preview.add_argument(
        "--stats",
        action="store_true",
        help="print JSON: covered pixels, mean and max march iterations per covered pixel (view march), "
        "mean shadow-march iterations, frame time",
    )

    bench = command("bench", "Measure what accuracy costs in time; write the reports to docs/.", _run_bench)
    bench.add_argument(
        "suite",
        choices=("bake", "effects", "goldens", "render", "unwrap"),
        help="bake: distance methods, stages, accuracy (the paper's Table 1); "
        "effects: the renderer's frame time with each effect on; goldens: which image metric tells a "
        "regression from rasteriser noise; render: every technique's accuracy against "
        "time (the paper's Table 2); unwrap: xatlas unwrapping time and atlas quality",
    )
    bench.add_argument("--quick", action="store_true", help="a small subset, for a quick look or a test")
    bench.add_argument(
        "--out", default="docs", metavar="DIR", help="folder for the report and plot (default %(default)s)"
    )

    demo = command("demo", "Run the whole pipeline on the built-in assets.", _run_demo)
    demo.add_argument(
        "--out", default="extrutool-demo", metavar="DIR", help="folder to write into (default %(default)s)"
    )
    demo.add_argument(
        "--figures",
        action="store_true",
        help="also the paper's Figures 1, 3 and 4 (figure-1.png: the map and three depths; figure-3.png: "
        "iterations; figure-4.png: outward extrusion)",
    )
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"extrutool: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help, --version, or a usage error already printed
        return int(exit_request.code or 0)
    with warnings.catch_warnings():
        warnings.simplefilter("always", ExtrutoolWarning)
        warnings.showwarning = _show_warning
        try:
            with limits_in_effect(**_limits_from(args)):
                args.run(args)
        except ExtrutoolError as error:
            if str(error):
                print(f"extrutool: error: {error}", file=sys.stderr)
            return error.exit_status
        except OSError as error:  # the file system said no: unwritable output, full disk, ...
            where = f"{error.filename}: " if error.filename else ""
            print(f"extrutool: error: {where}{error.strerror or error}", file=sys.stderr)
            return 1
        except MemoryError:
            print(f"extrutool: error: out of memory running '{args.command}'", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
