"""Render options: one frozen value, validated once, that every way of rendering takes.

``preview``, ``preview_views``, ``preview_stats``, the CLI's ``preview``, the pytest plugin and
the benchmarks all describe a frame with :class:`RenderOptions`. GL-free: building one loads no
OpenGL, so options are checked (and their errors reported) before a context exists.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from extrutool.core.camera import DEFAULT_FOV_DEG, DEFAULT_UP, Camera, frame_bounds
from extrutool.core.errors import UsageError
from extrutool.core.images import MAX_IMAGE_SIDE
from extrutool.core.march import MAX_STEPS_LIMIT
from extrutool.render.features import (
    DEBUG_VIEWS,
    DEFAULT_REFINE_STEPS,
    DEFAULT_WALL_NORMALS,
    MAX_LIGHTS,
    MAX_REFINE_STEPS,
    TECHNIQUES,
    WALL_NORMALS,
)

DEFAULT_SIZE = (512, 512)

Vector = tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class RenderOptions:
    """How to render a frame of an asset.

    - ``size``: (width, height) in pixels.
    - The camera: ``camera`` as given, or one framing the asset from ``eye`` towards ``target``
      (each defaults to a three-quarter view of the asset's bounds) with ``up`` and the vertical
      field of view ``fov_deg`` in degrees.
    - ``light``: a direction towards a light (world space), or up to :data:`MAX_LIGHTS` of them,
      whose light adds up; default one over the viewer's left shoulder.
    - ``debug``: one of :data:`DEBUG_VIEWS`, drawn instead of the shading: ``iterations`` (march
      steps as a heat map, white at the step budget), ``normals`` (world normal as RGB), ``depth``
      (0 on the polygon to 1 at the extrusion depth) or ``uv`` (where the ray met the extrusion).
    - ``shadows``: walls the extrusion hides from a light get none of it (a second march).
    - ``refine_steps``: bisection steps on outward-extrusion hits (0: none).
    - ``technique``: one of :data:`TECHNIQUES`: extrusion mapping, or for comparison a height-field
      method the paper measures itself against (``relief``, ``pom``, ``cone``, ``relaxed-cone``).
    - ``wall_normals``: one of :data:`WALL_NORMALS`: ``bilinear`` (the stored gradient read again,
      filtered, at the hit) or ``texel`` (from the texel the march met the wall in: one read fewer).
    - ``max_steps``: the march's step budget for this render, 1 to ``MAX_STEPS_LIMIT``; ``None``
      uses each material's own ``maxSteps`` (what the asset ships with).
    - ``stats``: also measure the march per pixel (``preview_stats`` sets it).
    """

    size: tuple[int, int] = DEFAULT_SIZE
    camera: Camera | None = None
    eye: Vector | None = None
    target: Vector | None = None
    up: Vector = DEFAULT_UP
    fov_deg: float = DEFAULT_FOV_DEG
    light: Vector | Sequence[Vector] | None = None
    debug: str | None = None
    shadows: bool = False
    refine_steps: int = DEFAULT_REFINE_STEPS
    technique: str = "extrusion"
    wall_normals: str = DEFAULT_WALL_NORMALS
    max_steps: int | None = None
    stats: bool = False

    def __post_init__(self) -> None:
        set_field = object.__setattr__  # normalise in place: the value is frozen from here on
        width, height = _integer(self.size[0], "image width"), _integer(self.size[1], "image height")
        if not (1 <= width <= MAX_IMAGE_SIDE and 1 <= height <= MAX_IMAGE_SIDE):
            raise UsageError(
                f"image size must be between 1x1 and {MAX_IMAGE_SIDE}x{MAX_IMAGE_SIDE}, got {width}x{height}"
            )
        set_field(self, "size", (width, height))
        for name in ("eye", "target"):
            if getattr(self, name) is not None:
                set_field(self, name, _vector(getattr(self, name), name))
        set_field(self, "up", _vector(self.up, "up", nonzero=True))
        if not (math.isfinite(self.fov_deg) and 0.0 < self.fov_deg < 180.0):
            raise UsageError(f"the field of view must be between 0 and 180 degrees, got {self.fov_deg}")
        set_field(self, "light", _lights(self.light))
        if self.debug is not None and self.debug not in DEBUG_VIEWS:
            raise UsageError(f"unknown debug view {self.debug!r}; choose one of {', '.join(DEBUG_VIEWS)}")
        refine = _integer(self.refine_steps, "refinement steps")
        if not 0 <= refine <= MAX_REFINE_STEPS:
            raise UsageError(f"refinement steps must be 0 to {MAX_REFINE_STEPS}, got {self.refine_steps}")
        set_field(self, "refine_steps", refine)
        if self.technique not in TECHNIQUES:
            raise UsageError(f"unknown technique {self.technique!r}; choose one of {', '.join(TECHNIQUES)}")
        if self.shadows and self.technique != "extrusion":
            raise UsageError(f"self-shadowing is extrusion mapping's; {self.technique} draws without it")
        if self.wall_normals not in WALL_NORMALS:
            raise UsageError(f"unknown wall normals {self.wall_normals!r}; choose one of {', '.join(WALL_NORMALS)}")
        if self.wall_normals != DEFAULT_WALL_NORMALS and self.technique != "extrusion":
            raise UsageError(
                f"wall normals from the march's texel are extrusion mapping's; {self.technique} reads them at the hit"
            )
        if self.max_steps is not None:
            steps = _integer(self.max_steps, "the step budget")
            if not 1 <= steps <= MAX_STEPS_LIMIT:
                raise UsageError(f"the step budget must be 1 to {MAX_STEPS_LIMIT} steps, got {self.max_steps}")
            set_field(self, "max_steps", steps)

    def view(self, bounds: np.ndarray) -> tuple[Camera, tuple[Vector, ...]]:
        """The camera and light directions of a frame of a scene with these ``bounds``: as given,
        or framing the bounds (and lit over the viewer's shoulder) where the options leave them out."""
        width, height = self.size
        camera = self.camera or frame_bounds(
            bounds, width / height, eye=self.eye, target=self.target, up=self.up, fov_deg=self.fov_deg
        )
        return camera, self.light or (default_light(camera),)

    @classmethod
    def of(cls, options: RenderOptions | None = None, **overrides: Any) -> RenderOptions:
        """``options`` (default: the defaults) with ``overrides`` applied, checked once.
        Unknown names are a :class:`UsageError` naming them."""
        unknown = sorted(set(overrides) - {field.name for field in fields(cls)})
        if unknown:
            raise UsageError(f"unknown render option(s): {', '.join(unknown)}")
        if options is None:
            return cls(**overrides)
        return replace(options, **overrides) if overrides else options


def default_light(camera: Camera) -> Vector:
    """A light over the viewer's left shoulder: walls facing up-left catch it, others fall in shade."""
    view = camera.view_matrix()
    right, up, backward = view[0, :3], view[1, :3], view[2, :3]
    light = backward + 0.8 * up - 0.6 * right
    return tuple(map(float, light / np.linalg.norm(light)))


def _integer(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float) or not float(value).is_integer():
        raise UsageError(f"{what} must be a whole number, got {value!r}")
    return int(value)


def _vector(value: object, what: str, *, nonzero: bool = False) -> Vector:
    try:
        numbers = tuple(float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        numbers = ()
    if len(numbers) != 3 or not all(math.isfinite(v) for v in numbers):
        raise UsageError(f"{what} must be three finite numbers, got {value!r}")
    if nonzero and not any(numbers):
        raise UsageError(f"{what} must not be zero")
    return numbers  # type: ignore[return-value]


def _lights(light: object) -> tuple[Vector, ...] | None:
    """``None`` (the default light, placed once the camera is known), or the directions checked."""
    if light is None:
        return None
    items = list(light)  # type: ignore[call-overload]
    directions = [items] if items and not isinstance(items[0], Sequence) else items
    if not 1 <= len(directions) <= MAX_LIGHTS:
        raise UsageError(f"give 1 to {MAX_LIGHTS} light directions of three numbers each")
    return tuple(_vector(direction, "a light direction", nonzero=True) for direction in directions)
