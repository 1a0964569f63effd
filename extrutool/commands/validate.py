"""``extrutool validate``: the Khronos glTF-Validator and extrutool's schema on an asset.

It reads the asset and decodes its maps, nothing more: no numba, OpenCV, trimesh or OpenGL.
"""

from __future__ import annotations

import argparse
import json

from extrutool.commands import arguments
from extrutool.core.errors import ExtrutoolError


class CheckFailed(ExtrutoolError):
    """A check that found problems (already printed): exit 1, no further message."""

    exit_status = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    arguments.add_limit_arguments(parser)
    parser.add_argument("asset", metavar="ASSET", help=".glb or .gltf asset")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON line")


def run(args: argparse.Namespace) -> None:
    from extrutool.gltf.validate import validate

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
        raise CheckFailed("")
