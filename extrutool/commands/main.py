"""The ``extrutool`` command: a thin layer over the library, whose defaults it shows.

Each command is a module beside this one (``add_arguments(parser)``, ``run(args)``),
imported only when it is the command given: ``extrutool --help`` loads none of them, and a
command loads the heavy libraries only when it runs.

Errors a user can fix print one line, ``extrutool: error: FILE: problem``, and exit with
status 2 (bad usage) or 1 (bad input), with no traceback and no output file left behind. A
failure that is not the input's (a broken install, a crash inside a dependency) exits 3 and says so.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import warnings
from collections.abc import Sequence

from extrutool._version import __version__
from extrutool.core.errors import ExtrutoolError, ExtrutoolWarning

#: Command name -> (its module, its one-line help): the help is here so that listing the commands
#: imports none of them.
COMMANDS = {
    "bake": (
        "extrutool.commands.bake",
        "Bake a shape image into an RGBA extrusion map (shape, distance, gradient).",
    ),
    "unwrap": (
        "extrutool.commands.unwrap",
        "UV-unwrap a mesh with xatlas (charts and packing) and write glTF 2.0 binary.",
    ),
    "validate": (
        "extrutool.commands.validate",
        "Check an asset: the Khronos glTF-Validator and extrutool's material schema.",
    ),
    "apply": (
        "extrutool.commands.apply",
        "Apply an extrusion map to a mesh with UVs and write glTF 2.0 binary.",
    ),
    "preview": (
        "extrutool.commands.preview",
        "Render a glTF asset headless (EGL) to an RGBA PNG.",
    ),
    "batch": (
        "extrutool.commands.batch",
        "Run a plan of many jobs (bake, apply, preview, validate) on warm workers, locally or on Dask.",
    ),
    "bench": (
        "extrutool.commands.bench",
        "Measure what accuracy costs in time; write the reports to docs/.",
    ),
    "demo": (
        "extrutool.commands.demo",
        "Run the whole pipeline on the built-in assets.",
    ),
    "gltf-transform": (
        "extrutool.commands.gltf_transform",
        "Run the gltf-transform CLI with extrutool's extension, which keeps the extrusion maps.",
    ),
}

#: Commands that hand every word after their name to another program unparsed (its own --help too).
PASS_THROUGH = {"gltf-transform"}


class _Parser(argparse.ArgumentParser):
    """argparse, but usage errors are one line and exit status 2, and a word that starts like a
    negative number is a value: ``--eye -1,2,3`` as well as ``--eye=-1,2,3``."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # argparse before Python 3.13 took only '-1' and '-1.5' for negative numbers, so
        # '-1,2,3' read as an unknown option and its flag "expected one argument". This is the
        # pattern Python 3.13 uses: "-", an optional ".", a digit. No extrutool option looks like it.
        self._negative_number_matcher = re.compile(r"-\.?\d")

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"extrutool: error: {message} (see '{self.prog} --help')\n")


def chosen_command(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names: its first word that is one (the top level takes no values)."""
    return next((word for word in argv if word in COMMANDS), None)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Every command with its help; only ``command``'s module is imported, for its arguments."""
    parser = _Parser(prog="extrutool", description="Per-pixel extrusion mapping: bake, apply, preview.")
    parser.add_argument("--version", action="version", version=f"extrutool {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name, (module_name, help_text) in COMMANDS.items():
        sub = commands.add_parser(name, help=help_text, description=help_text)
        if name == command:
            module = importlib.import_module(module_name)
            module.add_arguments(sub)
            sub.set_defaults(run=module.run)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"extrutool: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = chosen_command(argv)
    passed_on: list[str] | None = None
    if command in PASS_THROUGH:  # argparse would take an option among them for one of its own
        at = argv.index(command) + 1
        argv, passed_on = argv[:at], argv[at:]
    parser = build_parser(command)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help, --version, or a usage error already printed
        return int(exit_request.code or 0)
    if passed_on is not None:
        args.arguments = passed_on
    from extrutool.commands.arguments import limits_from
    from extrutool.core.limits import limits_in_effect

    with warnings.catch_warnings():
        warnings.simplefilter("always", ExtrutoolWarning)
        warnings.showwarning = _show_warning
        try:
            with limits_in_effect(**limits_from(args)):
                status = args.run(args)  # None, or the exit status of a program it ran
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
    return 0 if status is None else int(status)


if __name__ == "__main__":
    sys.exit(main())
