"""Render options: one frozen value, validated once, that every way of rendering takes.

``preview``, ``preview_views``, ``preview_stats``, the CLI's ``preview``, the pytest plugin and
the benchmarks all describe a frame with :class:`RenderOptions`. GL-free: building one loads no
OpenGL, so options are checked (and their errors reported) before a context exists.
"""

from __future__ import annotations

import math
import numbers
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

#: The preview's lights (docs/rendering.md, "Shading: glTF materials"): the key lights share this
#: irradiance, and a grey hemisphere (radiance straight up and straight down, linear; +Y is up)
#: lights every point, so metals reflect something and shade never goes black.
KEY_IRRADIANCE = 2.6
SKY_RADIANCE = 0.35
GROUND_RADIANCE = 0.10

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
        size = tuple(self.size) if isinstance(self.size, Sequence | np.ndarray) else ()
        if len(size) != 2:
            raise UsageError(f"image size must be (width, height), got {self.size!r}")
        width, height = _integer(size[0], "image width"), _integer(size[1], "image height")
        if not (1 <= width <= MAX_IMAGE_SIDE and 1 <= height <= MAX_IMAGE_SIDE):
            raise UsageError(
                f"image size must be between 1x1 and {MAX_IMAGE_SIDE}x{MAX_IMAGE_SIDE}, got {width}x{height}"
            )
        set_field(self, "size", (width, height))
        for name in ("eye", "target"):
            if getattr(self, name) is not None:
                set_field(self, name, _vector(getattr(self, name), name))
        set_field(self, "up", _vector(self.up, "up", nonzero=True))
        if self.eye is not None and self.eye == self.target:
            raise UsageError("the camera's eye and target must differ")
        if self.camera is not None and not isinstance(self.camera, Camera):
            raise UsageError(f"camera must be an extrutool.Camera, got {type(self.camera).__name__}")
        fov = _number(self.fov_deg, "the field of view")
        if not 0.0 < fov < 180.0:
            raise UsageError(f"the field of view must be between 0 and 180 degrees, got {self.fov_deg}")
        set_field(self, "fov_deg", fov)
        for name in ("shadows", "stats"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise UsageError(f"{name} must be True or False, got {getattr(self, name)!r}")
            set_field(self, name, bool(getattr(self, name)))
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

    @property
    def light_count(self) -> int:
        """How many lights a frame has: those given, or the one default light."""
        return len(self.light) if self.light else 1

    def resolved(self, bounds: np.ndarray) -> RenderOptions:
        """These options for a scene with these ``bounds``, camera and lights made explicit: as
        given, or framing the bounds (lit over the viewer's shoulder) where the options leave them
        out. The previews resolve before they open a GL context, so a camera that cannot be made
        is a usage error there, not after the upload."""
        if self.camera is not None and self.light is not None:
            return self
        width, height = self.size
        camera = self.camera or frame_bounds(
            bounds, width / height, eye=self.eye, target=self.target, up=self.up, fov_deg=self.fov_deg
        )
        return replace(self, camera=camera, light=self.light or (default_light(camera),))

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


def _number(value: object, what: str) -> float:
    """A finite real number (Python's or numpy's; not a bool, not text)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise UsageError(f"{what} must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise UsageError(f"{what} must be finite, got {value!r}")
    return float(value)


def _integer(value: object, what: str) -> int:
    """A whole number, given as an int or a float without a fraction (numpy's too)."""
    try:
        number = _number(value, what)
    except UsageError:
        number = None
    if number is None or not number.is_integer():
        raise UsageError(f"{what} must be a whole number, got {value!r}")
    return int(number)


def _vector(value: object, what: str, *, nonzero: bool = False) -> Vector:
    array = np.asarray(value, dtype=object).reshape(-1) if not isinstance(value, str) else np.empty(0)
    try:
        values = tuple(_number(v, what) for v in array)
    except UsageError:
        values = ()
    if len(values) != 3:
        raise UsageError(f"{what} must be three finite numbers, got {value!r}")
    if nonzero and not any(values):
        raise UsageError(f"{what} must not be zero")
    return values  # type: ignore[return-value]


def _lights(light: object) -> tuple[Vector, ...] | None:
    """``None`` (the default light, placed once the camera is known), or the directions checked:
    one direction of three numbers, or a list (or N x 3 array) of up to :data:`MAX_LIGHTS`."""
    if light is None:
        return None
    try:
        array = np.asarray(light, dtype=np.float64)
    except (TypeError, ValueError):
        raise UsageError(f"give 1 to {MAX_LIGHTS} light directions of three numbers each, got {light!r}") from None
    directions = array.reshape(1, 3) if array.shape == (3,) else array
    if directions.ndim != 2 or directions.shape[1] != 3 or not 1 <= len(directions) <= MAX_LIGHTS:
        raise UsageError(f"give 1 to {MAX_LIGHTS} light directions of three numbers each")
    return tuple(_vector(direction, "a light direction", nonzero=True) for direction in directions.tolist())
