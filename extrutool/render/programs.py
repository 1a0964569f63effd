"""Shader programs composed from feature flags and cached by their canonical key.

Only structural choices become ``#define``s (the flags, refinement's step count and the number of
lights: loop bounds, which the compiler then unrolls, so each light count has its own
program); numbers stay uniforms, so the number of programs stays small and a parameter change
never recompiles. Shader sources are the ``.glsl`` files
shipped in the package (``extrutool/shaders``, from the repository's ``shaders/``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources

import moderngl

from ..material import MAX_STEPS_LIMIT
from . import DEBUG_VIEWS, DEFAULT_WALL_NORMALS, MAX_LIGHTS, MAX_REFINE_STEPS, TECHNIQUES, WALL_NORMALS

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)
_MAX_INCLUDE_DEPTH = 8


@dataclass(frozen=True)
class RenderFeatures:
    """What a primitive's material and the frame need compiled in. Use :meth:`canonical`."""

    extrusion: bool = False
    tiled: bool = False  # map repeats over the face and is not periodic: steps stop at copy edges
    debug_view: str | None = None  # one of DEBUG_VIEWS, drawn instead of the shading
    stats: bool = False  # a second output with iterations and hit depth per pixel
    depth_write: bool = False  # the hit's depth, for scenes where extrusions meet other surfaces
    outward: bool = False  # walls on a level set of the distance (paper 4.3), not the shape's edge
    shadows: bool = False  # walls shadowed by the extrusion itself, by a second march to each light
    refine: int = 0  # bisection steps on outward hits (a constant: see extrusion_march.glsl)
    non_square: bool = False  # W != H: steps scale x and y by their own texel counts
    double_sided: bool = False  # back faces drawn too, each with its own extrusion into the surface
    technique: str = "extrusion"  # one of TECHNIQUES: the paper's march, or a height-field method
    lights: int = 1  # directional lights shaded (a loop bound the compiler unrolls; 0 in debug views)
    wall_normals: str = DEFAULT_WALL_NORMALS  # one of WALL_NORMALS: the gradient read again, or the march's texel's

    def canonical(self) -> RenderFeatures:
        """Drop flags that cannot matter, so equivalent requests share one program."""
        if self.debug_view is not None and self.debug_view not in DEBUG_VIEWS:
            raise ValueError(f"unknown debug view {self.debug_view!r}; choose one of {', '.join(DEBUG_VIEWS)}")
        if (
            isinstance(self.refine, bool)
            or not isinstance(self.refine, int)
            or not 0 <= self.refine <= MAX_REFINE_STEPS
        ):
            raise ValueError(f"refinement steps must be an integer from 0 to {MAX_REFINE_STEPS}, got {self.refine!r}")
        if isinstance(self.lights, bool) or not isinstance(self.lights, int) or not 0 <= self.lights <= MAX_LIGHTS:
            raise ValueError(f"the light count must be an integer from 0 to {MAX_LIGHTS}, got {self.lights!r}")
        if self.debug_view is not None and self.lights:
            # A debug view draws no lighting: it shares one program whatever the lights.
            return replace(self, lights=0).canonical()
        if self.technique not in TECHNIQUES:
            raise ValueError(f"unknown technique {self.technique!r}; choose one of {', '.join(TECHNIQUES)}")
        if self.wall_normals not in WALL_NORMALS:
            raise ValueError(f"unknown wall normals {self.wall_normals!r}; choose one of {', '.join(WALL_NORMALS)}")
        if self.debug_view not in (None, "normals") and self.wall_normals != DEFAULT_WALL_NORMALS:
            # Only the shading and the normals view show a wall normal.
            return replace(self, wall_normals=DEFAULT_WALL_NORMALS).canonical()
        if not self.extrusion:
            return replace(
                self,
                tiled=False,
                depth_write=False,
                outward=False,
                shadows=False,
                refine=0,
                non_square=False,
                technique="extrusion",
                wall_normals=DEFAULT_WALL_NORMALS,
            )
        key = self
        if key.technique != "extrusion":
            # The height-field methods draw the shape's plain outline and shadow nothing: outward
            # extrusion, its refinement, self-shadowing and per-copy limits are extrusion mapping's.
            # Their normals are read at the hit, as a normal map is.
            key = replace(key, outward=False, refine=0, shadows=False, tiled=False, wall_normals=DEFAULT_WALL_NORMALS)
        # A debug view draws no lighting, so a shadow march would be wasted work; the iterations
        # view counts the march alone, so refining its hits would change nothing it shows.
        if key.debug_view is not None:
            key = replace(key, shadows=False)
        if key.debug_view == "iterations":
            key = replace(key, refine=0)
        # The texel walk lands its first sample inside the shape within a hundredth of a texel of
        # the wall (it steps to texel edges near walls), so bisection has nothing to refine there;
        # outward level sets are crossed in quarter-texel steps and need it.
        if not key.outward:
            key = replace(key, refine=0)
        # The outward march reads the distance alone, from four texels around the level set: no
        # texel of its holds the hit's gradient, so its walls read it again in any case.
        if key.outward:
            key = replace(key, wall_normals=DEFAULT_WALL_NORMALS)
        return key

    def defines(self) -> dict[str, str]:
        """The ``#define`` lines this key compiles with (besides the shared constants)."""
        key = self.canonical()
        flags = {
            "FEATURE_EXTRUSION": key.extrusion,
            "FEATURE_TILED": key.tiled,
            "FEATURE_STATS": key.stats,
            "FEATURE_DEPTH_WRITE": key.depth_write,
            "FEATURE_OUTWARD": key.outward,
            "FEATURE_SHADOWS": key.shadows,
            "FEATURE_NON_SQUARE": key.non_square,
            "FEATURE_DOUBLE_SIDED": key.double_sided,
            "FEATURE_TEXEL_NORMALS": key.wall_normals == "texel",
        }
        defines = {name: "1" for name, on in flags.items() if on}
        defines["LIGHT_COUNT"] = str(key.lights)
        if key.refine:
            defines["FEATURE_REFINE"] = str(key.refine)
        if key.technique != "extrusion":
            defines.update(
                {f"TECHNIQUE_{name.upper().replace('-', '_')}": str(code) for name, code in TECHNIQUES.items()}
            )
            defines["FEATURE_TECHNIQUE"] = str(TECHNIQUES[key.technique])
        if key.debug_view is not None:
            defines.update({f"DEBUG_VIEW_{name.upper()}": str(code) for name, code in DEBUG_VIEWS.items()})
            defines["FEATURE_DEBUG_VIEW"] = str(DEBUG_VIEWS[key.debug_view])
        if key.extrusion and (key.stats or key.debug_view == "iterations"):
            defines["MARCH_COUNTS_STEPS"] = "1"
        return defines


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
    defines = {
        "MAX_STEPS_LIMIT": str(MAX_STEPS_LIMIT),
        "MAX_LIGHTS": str(MAX_LIGHTS),
        **features.defines(),
    }
    # Extension directives must precede every declaration, so they go first of all.
    extensions = "#extension GL_ARB_conservative_depth : enable\n" if features.canonical().depth_write else ""
    lines = "".join(f"#define {key} {value}\n" for key, value in defines.items())
    return f"{version}{newline}{extensions}{lines}{body}"


class ProgramCache:
    """Compiled programs of one context, keyed by fragment shader and canonical features."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._programs: dict[tuple[str, RenderFeatures], moderngl.Program] = {}

    def get(self, features: RenderFeatures, fragment: str = "surface.frag") -> moderngl.Program:
        """The program for ``features``; ``fragment`` names another fragment stage (benchmarks)."""
        key = (fragment, features.canonical())
        if key not in self._programs:
            self._programs[key] = self.ctx.program(
                vertex_shader=compose("surface.vert", key[1]), fragment_shader=compose(fragment, key[1])
            )
        return self._programs[key]
