"""The package's layering contract (pyproject.toml's [tool.importlinter], docs/architecture.md):
the folders are the pipeline and each imports only the layers below it; GL stays in render,
xatlas in unwrap, numba in the bake; no module imports the package's own ``__init__``; glTF's
codes are declared once. Checked with import-linter, the way a maintainer runs it."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "extrutool"


def _lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the package under ``root``, with that folder's pyproject.toml."""
    command = [
        sys.executable,
        "-c",
        "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())",
        "--no-cache",
        "--no-logo",
        str(root / "pyproject.toml"),
    ]
    environment = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(command, cwd=root, env=environment, capture_output=True, text=True, check=False)


def test_the_layering_contract_is_kept():
    result = _lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout, result.stdout


@pytest.mark.parametrize(
    ("module", "line", "contract"),
    [
        ("extrutool/baking/atlas.py", "import extrutool.gltf.document", "Pipeline layers"),
        ("extrutool/core/errors.py", "import extrutool.commands.main", "Pipeline layers"),
        ("extrutool/gltf/attach.py", "import moderngl", "OpenGL stays in the renderer"),
        ("extrutool/render/renderer.py", "import xatlas", "xatlas stays in unwrap"),
    ],
)
def test_the_contract_catches_an_import_that_breaks_it(tmp_path, module, line, contract):
    """Each kind of break, planted in a copy of the package, fails the check: it can fail."""
    copy = tmp_path / "project"
    shutil.copytree(PACKAGE, copy / "extrutool", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
    target = copy / module
    target.write_text(target.read_text() + f"\n{line}  # planted by the test\n")
    result = _lint_imports(copy)
    assert result.returncode != 0, result.stdout
    assert re.search(rf"{re.escape(contract)}.* BROKEN", result.stdout), result.stdout


def _imports_of(path: Path) -> list[tuple[str, list[str], int]]:
    """(module imported from, names, relative level) of every import statement in ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            found.append((node.module or "", [alias.name for alias in node.names], node.level))
        elif isinstance(node, ast.Import):
            found.extend((alias.name, [], 0) for alias in node.names)
    return found


def test_no_module_imports_the_package_init():
    """``extrutool/__init__.py`` is the public face, loaded lazily; a module reaching up into it
    (``from extrutool import X``, ``from . import X`` at the top) would tie the layers to it."""
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "__init__.py":
            continue
        depth = len(path.relative_to(PACKAGE).parts) - 1  # folders below extrutool/
        for module, names, level in _imports_of(path):
            to_root = (level == 0 and module == "extrutool") or (level > 0 and level - 1 == depth and not module)
            if to_root and not all((PACKAGE / name).is_dir() or (PACKAGE / f"{name}.py").is_file() for name in names):
                offenders.append(f"{path.relative_to(ROOT)}: imports {names} from the package's __init__")
    assert not offenders, offenders


def test_gltf_codes_are_declared_once():
    """glTF's numeric codes, extension names and file suffixes live in extrutool/gltf/constants.py
    alone: no other module assigns one of its names or spells one of its codes out."""
    from extrutool.gltf import constants

    names = [name for name in vars(constants) if name.isupper()]
    assigned = re.compile(rf"^({'|'.join(names)})\b[^=\n]*=[^=]", re.M)
    codes = r"\b(51(20|21|22|23|25|26)|3496[23]|9728|9729|9987|10497)\b"  # componentTypes, targets, samplers
    spelled = re.compile(rf"{codes}|\(None, 4\)|\"KHR_(texture_transform|mesh_quantization)\"")
    elsewhere = [
        f"{path.relative_to(ROOT)}: {match.group(0)}"
        for path in PACKAGE.rglob("*.py")
        if path.name != "constants.py"
        for match in (*assigned.finditer(path.read_text()), *spelled.finditer(path.read_text()))
    ]
    assert not elsewhere, elsewhere
