"""Shader programs composed from a feature key (:mod:`extrutool.render.features`) and cached by
its canonical form. Shader sources are the ``.glsl`` files shipped in the package
(``extrutool/shaders``, from the repository's ``shaders/``).
"""

from __future__ import annotations

import re
from functools import cache
from importlib import resources

import moderngl

from extrutool.render.features import SHARED_DEFINES, RenderFeatures

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)
_MAX_INCLUDE_DEPTH = 8


@cache
def shader_source(name: str) -> str:
    """The text of a shader file shipped with the package."""
    return resources.files("extrutool.shaders").joinpath(name).read_text(encoding="utf-8")


def _expand_includes(source: str, seen: frozenset[str], depth: int) -> str:
    if depth > _MAX_INCLUDE_DEPTH:
        raise ValueError("shader includes nest too deeply (a cycle?)")

    def replace_include(match: re.Match[str]) -> str:
        name = match.group(1)
        if name in seen:
            return f"// {name} already included"
        return (
            f"// --- begin {name}\n{_expand_includes(shader_source(name), seen | {name}, depth + 1)}\n// --- end {name}"
        )

    return _INCLUDE.sub(replace_include, source)


def compose(name: str, features: RenderFeatures) -> str:
    """Shader ``name`` with includes expanded and feature defines inserted after ``#version``."""
    source = _expand_includes(shader_source(name), frozenset({name}), 0)
    version, newline, body = source.partition("\n")
    if not version.startswith("#version"):
        raise ValueError(f"shader {name} must start with #version")
    defines = {**SHARED_DEFINES, **features.defines()}
    # Extension directives must precede every declaration, so they go first of all.
    extensions = "#extension GL_ARB_conservative_depth : enable\n" if features.canonical().depth_write else ""
    lines = "".join(f"#define {key} {value}\n" for key, value in defines.items())
    return f"{version}{newline}{extensions}{lines}{body}"


class ProgramCache:
    """Compiled surface programs of one context (``surface.vert`` and ``surface.frag``), keyed by
    canonical features."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._programs: dict[RenderFeatures, moderngl.Program] = {}

    def get(self, features: RenderFeatures) -> moderngl.Program:
        """The program for ``features``."""
        key = features.canonical()
        if key not in self._programs:
            self._programs[key] = self.ctx.program(
                vertex_shader=compose("surface.vert", key), fragment_shader=compose("surface.frag", key)
            )
        return self._programs[key]
