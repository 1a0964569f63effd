"""``extrutool gltf-transform ARGS...``: the gltf-transform CLI, with extrutool's extension.

Every word after the command's name goes to gltf-transform as it is (main.py hands them over
unparsed, ``--help`` included); the CLI's exit status is this command's.
"""

from __future__ import annotations

import argparse
import textwrap

from extrutool.core.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "arguments",
        nargs=argparse.REMAINDER,
        metavar="ARGS",
        help="gltf-transform's command, files and options, e.g. 'optimize in.glb out.glb'",
    )


def run(args: argparse.Namespace) -> int:
    from extrutool.gltf.transform import HELP_NOTE, gltf_transform

    words = list(args.arguments)
    status = gltf_transform(words or ["--help"])
    if not words or words[0] == "help" or {"-h", "--help"} & set(words):
        print("\n" + textwrap.fill(HELP_NOTE, 96, initial_indent="  ", subsequent_indent="  ") + "\n")
    if not words:
        raise UsageError("gltf-transform needs a command, e.g. 'extrutool gltf-transform copy in.glb out.glb'")
    return status
