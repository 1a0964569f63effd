"""``extrutool gltf-transform``: the gltf-transform CLI with extrutool's extension registered.

gltf-transform renumbers textures and drops what no property it knows refers to, so on its own
it loses the extrusion map that only a material's ``extras.extrutool`` points at. The npm package
``@extrutool/gltf-transform`` (``js/gltf-transform/`` in a source checkout) is a gltf-transform
extension that turns those extras into graph references, and its ``gltf-transform.config.mjs``
registers it for the CLI's ``--config`` option. This module runs the real CLI
(``@gltf-transform/cli``, pinned at :data:`CLI_VERSION`) with that configuration, the user's
arguments untouched, its output (the CLI logs to stdout) streamed through as it comes.

Both packages are looked up as the validator is (:func:`~extrutool.gltf.validate.find_node_modules`):
in ``EXTRUTOOL_NODE_MODULES``, then in a ``node_modules`` folder above this package, never in the
working directory. Nothing is downloaded, and the CLI's network reads stay off (``--allow-net``
is the user's to give).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from extrutool.core.errors import ExtrutoolError, UsageError
from extrutool.core.fileio import GLTF_FILE_SUFFIXES, check_output_path
from extrutool.gltf.validate import find_node_modules

CLI_PACKAGE = "@gltf-transform/cli"
CLI_VERSION = "4.5.1"  # the version the extension is built and tested against (package-lock.json)
EXTENSION_PACKAGE = "@extrutool/gltf-transform"
_CONFIG_EXPORT = "./config"  # the extension's package.json exports its CLI configuration here
_CONFIG_FILE = "gltf-transform.config.mjs"

#: What ``extrutool gltf-transform --help`` adds below the CLI's own help.
HELP_NOTE = (
    "extrutool gltf-transform runs this CLI with '--config' set to extrutool's extension "
    f"({EXTENSION_PACKAGE}), so every command keeps and re-indexes the extrusion maps of "
    "extrutool's materials; everything else is gltf-transform's own (docs/gltf-transform.md)."
)


class GltfTransformUnavailable(ExtrutoolError):
    """node, the gltf-transform CLI or extrutool's extension is missing (set-up, not bad input)."""

    exit_status = 1


@dataclass(frozen=True)
class GltfTransformInstall:
    """Where the pieces are: node, the CLI script node runs, and the extension's configuration."""

    node: str
    cli: Path
    config: Path


def find_gltf_transform() -> GltfTransformInstall:
    """node, the CLI and the extension's config file; :class:`GltfTransformUnavailable` naming
    what to install when any of them is missing."""
    node = shutil.which("node")
    if node is None:
        raise GltfTransformUnavailable(
            "extrutool gltf-transform needs node (Node.js 18 or later) on PATH, and then the npm packages "
            f"{CLI_PACKAGE} and {EXTENSION_PACKAGE}: {_install_hint()}"
        )
    modules = find_node_modules(CLI_PACKAGE, EXTENSION_PACKAGE)
    if modules is None:
        raise GltfTransformUnavailable(
            f"extrutool gltf-transform needs the npm packages {CLI_PACKAGE} and {EXTENSION_PACKAGE} in one "
            f"node_modules folder: {_install_hint()}"
        )
    config = _config_file(modules / EXTENSION_PACKAGE)
    return GltfTransformInstall(node, _cli_script(modules), config)


def _install_hint() -> str:
    source = Path(__file__).resolve().parents[2] / "js" / "gltf-transform"
    extension = source if (source / "package.json").is_file() else Path("<extrutool source>/js/gltf-transform")
    return (
        f"run 'npm ci' in a source checkout, or 'npm install {CLI_PACKAGE}@{CLI_VERSION} {extension}' "
        "and set EXTRUTOOL_NODE_MODULES to the node_modules folder it made"
    )


def _cli_script(modules: Path) -> Path:
    """The CLI's entry script. npm's ``.bin/gltf-transform`` link is the same file under the name
    the CLI's help then shows (it names itself after the script it was started as)."""
    script = modules / CLI_PACKAGE / "bin" / "cli.js"
    if not script.is_file():
        raise GltfTransformUnavailable(f"{script}: the {CLI_PACKAGE} package has no bin/cli.js: {_install_hint()}")
    named = modules / ".bin" / "gltf-transform"
    if named.is_symlink() and named.resolve() == script.resolve():
        return named
    return script


def _config_file(package: Path) -> Path:
    """The extension's CLI configuration: what its package.json exports as ``./config``, else the
    conventional file name at its root."""
    try:
        exports = json.loads((package / "package.json").read_text(encoding="utf-8")).get("exports")
    except (OSError, ValueError, AttributeError):
        exports = None
    target = exports.get(_CONFIG_EXPORT) if isinstance(exports, dict) else None
    if isinstance(target, dict):  # a conditional export: {"import": "./x.mjs", "default": ...}
        target = target.get("import") or target.get("default")
    config = package / (target if isinstance(target, str) else _CONFIG_FILE)
    if not config.is_file():
        raise GltfTransformUnavailable(
            f"{config}: {EXTENSION_PACKAGE} has no CLI configuration file (a partial install?): {_install_hint()}"
        )
    return config


def _check_arguments(args: Sequence[str]) -> None:
    for word in args:
        if word == "--config" or word.startswith("--config="):
            raise UsageError(
                "extrutool gltf-transform supplies its own --config (extrutool's extension); to use a "
                f"configuration of your own, register {EXTENSION_PACKAGE}'s extension in it "
                "(js/gltf-transform/README.md) and run gltf-transform itself with --config"
            )


def gltf_transform_command(args: Sequence[str], install: GltfTransformInstall | None = None) -> list[str]:
    """The command line that runs gltf-transform with ``args`` and extrutool's configuration.
    The configuration comes last: the CLI reads ``--config`` before it parses anything, but
    accepts options only after the command's name."""
    args = [str(word) for word in args]
    _check_arguments(args)
    install = install or find_gltf_transform()
    return [install.node, str(install.cli), *args, "--config", str(install.config)]


def gltf_transform(args: Sequence[str]) -> int:
    """Run ``gltf-transform ARGS... --config <extrutool's>``; its output goes straight to this
    process's stdout and stderr. Returns the CLI's exit status (a signal's as a shell gives it,
    128 + the signal's number). Raises :class:`~extrutool.core.errors.UsageError` for a ``--config``
    of the user's or an output that is an input, and :class:`GltfTransformUnavailable` when node
    or a package is missing. A run that fails removes the output it may have begun, unless that
    file was there before."""
    command = gltf_transform_command(args)
    output = _checked_output([str(word) for word in args])
    existed = output is not None and output.exists()
    sys.stdout.flush()  # what this process printed comes before what the CLI prints
    sys.stderr.flush()
    status = subprocess.run(command, check=False).returncode
    if status != 0 and output is not None and not existed:
        output.unlink(missing_ok=True)  # a failed run leaves nothing behind, as extrutool's own commands
    return 128 + -status if status < 0 else status


def _checked_output(args: list[str]) -> Path | None:
    """The output of a command that reads and writes glTF files (``COMMAND IN... OUT``: the last
    glTF path given), checked as extrutool's own commands check theirs: its folder exists and it
    is none of the inputs (``copy a.glb a.glb`` would otherwise write over the asset it reads).
    None for a command naming one file or none (``inspect``, ``validate``)."""
    paths = [word for word in args if not word.startswith("-") and Path(word).suffix.lower() in GLTF_FILE_SUFFIXES]
    if len(paths) < 2:
        return None
    return check_output_path(paths[-1], *paths[:-1])
