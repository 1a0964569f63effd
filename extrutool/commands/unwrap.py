"""``extrutool unwrap``: a mesh in, the mesh with an xatlas UV atlas out (glTF 2.0 binary)."""

from __future__ import annotations

import argparse

from extrutool.commands import arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    arguments.add_limit_arguments(parser)
    parser.add_argument("mesh", metavar="MESH", help="mesh: .glb, .gltf, .obj, .ply or .stl")
    parser.add_argument("-o", "--output", required=True, metavar="OUT.glb", help="asset to write")
    arguments.add_unwrap_arguments(parser)
    parser.add_argument(
        "--replace-uvs", action="store_true", help="write the atlas as TEXCOORD_0 instead of adding a UV set"
    )


def run(args: argparse.Namespace) -> None:
    from extrutool.core.fileio import check_output_path
    from extrutool.gltf.document import load_document
    from extrutool.unwrap.unwrap import unwrap_document

    output = check_output_path(args.output, args.mesh)
    arguments.require_suffix(output, (".glb",))
    options = arguments.unwrap_options(args)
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
