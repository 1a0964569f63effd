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
