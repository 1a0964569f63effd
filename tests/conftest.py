"""Shared fixtures: the one GL context (checked for GL errors around each test), paths."""

from __future__ import annotations

import os

import pytest

from extrutool.render.context import RenderEnvironmentError, get_context


@pytest.fixture
def gl():
    """The headless context; a test that leaves a GL error behind fails."""
    try:
        ctx = get_context()
    except RenderEnvironmentError as error:
        if os.environ.get("CI"):
            raise  # CI installs Mesa: a missing context there is a failure, never a skip
        pytest.skip(f"no headless OpenGL here: {error}")
    assert ctx.error == "GL_NO_ERROR", "a previous test left a GL error"
    yield ctx
    assert ctx.error == "GL_NO_ERROR"


REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VALIDATOR_SCRIPT = os.path.join(REPO, "tests", "gltf_validator.cjs")


@pytest.fixture(scope="session")
def gltf_validator():
    """A function running the Khronos glTF-Validator on a file and returning its report."""
    import json
    import shutil
    import subprocess

    node = shutil.which("node")
    installed = os.path.isdir(os.path.join(REPO, "node_modules", "gltf-validator"))
    if not (node and installed):
        reason = "the Khronos glTF-Validator needs node and 'npm ci' (the README's test command runs it)"
        if os.environ.get("CI"):
            pytest.fail(reason)
        pytest.skip(reason)

    def validate(path) -> dict:
        result = subprocess.run(
            [node, VALIDATOR_SCRIPT, str(path)], capture_output=True, text=True, cwd=REPO, check=False
        )
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    return validate


def assert_valid_gltf(report: dict) -> None:
    """Zero errors and zero warnings; the messages are shown when not."""
    issues = report["issues"]
    problems = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, problems
