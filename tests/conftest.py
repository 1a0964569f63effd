"""Shared fixtures: the one GL context (checked for GL errors around each test), paths."""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

import pytest

from extrutool.render.context import RenderEnvironmentError, get_context
from extrutool.testing.ci import running_in_ci

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def gl():
    """The headless context; a test that leaves a GL error behind fails."""
    try:
        ctx = get_context()
    except RenderEnvironmentError as error:
        if running_in_ci():
            raise  # CI installs Mesa: a missing context there is a failure, never a skip
        pytest.skip(f"no headless OpenGL here: {error}")
    assert ctx.error == "GL_NO_ERROR", "a previous test left a GL error"
    yield ctx
    assert ctx.error == "GL_NO_ERROR"


@pytest.fixture(scope="session")
def gltf_validator():
    """A function running the Khronos glTF-Validator on a file and returning its report (the
    same runner as ``extrutool validate``)."""
    from extrutool.gltf.validate import khronos_report

    if not _validator_available():
        if running_in_ci():
            pytest.fail(VALIDATOR_MISSING)
        pytest.skip(VALIDATOR_MISSING)
    return khronos_report


VALIDATOR_MISSING = "the Khronos glTF-Validator needs node and 'npm ci' (the README's test command runs it)"

#: Files tests write broken on purpose (bad-input cases): the only .glb files not validated.
DELIBERATELY_INVALID: set[Path] = set()
_validated: set[Path] = set()


def deliberately_invalid(path: Path) -> Path:
    """Register a .glb a test writes broken on purpose, so the every-asset check skips it."""
    DELIBERATELY_INVALID.add(Path(path).resolve())
    return path


def _validator_available() -> bool:
    from extrutool.gltf.validate import find_node_modules

    return bool(shutil.which("node") and find_node_modules())


def _validate_written(folder: Path) -> None:
    """Every .glb under ``folder`` not yet checked passes the Khronos validator cleanly."""
    from extrutool.gltf.validate import khronos_reports

    files = sorted(p.resolve() for p in folder.rglob("*.glb") if p.resolve() not in DELIBERATELY_INVALID | _validated)
    files = [p for p in files if p.stat().st_size > 0]
    if not files:
        return
    _validated.update(files)
    for path, report in zip(files, khronos_reports(files), strict=True):
        issues = report["issues"]
        problems = [m for m in issues["messages"] if m["severity"] <= 1]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, f"{path.name}: {problems}"


@pytest.fixture(autouse=True)
def _every_written_asset_validates(request):
    """Issue 5: every glb the project writes, in every test that writes one, passes the Khronos
    validator with no errors and no warnings (checked after the test, one node call)."""
    # Asked for now, so that tmp_path outlives this fixture's check.
    folder = request.getfixturevalue("tmp_path") if "tmp_path" in request.fixturenames else None
    yield
    if folder is None:
        return
    if not _validator_available():
        if running_in_ci():
            pytest.fail(VALIDATOR_MISSING)
        warnings.warn(f"written assets not validated: {VALIDATOR_MISSING}", stacklevel=1)
        return
    _validate_written(folder)


@pytest.fixture(autouse=True, scope="session")
def _every_shared_asset_validates(tmp_path_factory):
    """The same for assets written into module- and session-wide folders, at the end."""
    yield
    if _validator_available():
        _validate_written(tmp_path_factory.getbasetemp())
    elif running_in_ci():
        pytest.fail(VALIDATOR_MISSING)


def assert_valid_gltf(report: dict) -> None:
    """Zero errors and zero warnings; the messages are shown when not."""
    issues = report["issues"]
    problems = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, problems
