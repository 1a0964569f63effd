"""Cameras: look-at view, perspective projection (vertical FOV in degrees), auto-framing.

Pure numpy and OpenGL conventions (right-handed, clip z in [-w, w]); matrices are row-major
numpy arrays, transposed on upload by the renderer.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace

import numpy as np

from extrutool.core.errors import UsageError

DEFAULT_FOV_DEG = 35.0
MAX_ORBIT_VIEWS = 360  # views of one orbit (preview --orbit N)
DEFAULT_UP = (0.0, 1.0, 0.0)
#: The direction the auto-framed camera looks from: 35 degrees round from +Z towards +X and
#: 30 degrees up, a three-quarter view that shows front, side and top of a box.
DEFAULT_VIEW_DIRECTION = (
    math.sin(math.radians(35)) * math.cos(math.radians(30)),
    math.sin(math.radians(30)),
    math.cos(math.radians(35)) * math.cos(math.radians(30)),
)


@dataclass(frozen=True)
class Camera:
    """A perspective camera. ``near``/``far`` of None are chosen from the scene bounds."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = DEFAULT_UP
    fov_deg: float = DEFAULT_FOV_DEG
    near: float | None = None
    far: float | None = None

    def __post_init__(self) -> None:
        values = (*self.eye, *self.target, *self.up, self.fov_deg)
        if not all(math.isfinite(v) for v in values):
            raise UsageError("camera values must be finite")
        if not 0.0 < self.fov_deg < 180.0:
            raise UsageError(f"field of view must be between 0 and 180 degrees, got {self.fov_deg}")
        if np.linalg.norm(np.subtract(self.target, self.eye)) <= 0.0:
            raise UsageError("camera eye and target must differ")
        if np.linalg.norm(self.up) <= 0.0:
            raise UsageError("camera up direction must not be zero")

    def turned(self, degrees: float) -> Camera:
        """The camera moved round its target by ``degrees`` about its up direction, at the same
        distance, still looking at the target."""
        axis = np.asarray(self.up, np.float64) / np.linalg.norm(self.up)
        offset = np.subtract(self.eye, self.target)
        t = math.radians(degrees)
        rotated = (
            offset * math.cos(t) + np.cross(axis, offset) * math.sin(t) + axis * axis.dot(offset) * (1 - math.cos(t))
        )
        return replace(self, eye=tuple(map(float, np.add(self.target, rotated))))

    def view_matrix(self) -> np.ndarray:
        """World-to-eye 4x4 matrix (the camera looks down -Z)."""
        eye = np.asarray(self.eye, np.float64)
        forward = np.asarray(self.target, np.float64) - eye
        forward /= np.linalg.norm(forward)
        up = np.asarray(self.up, np.float64)
        right = np.cross(forward, up)
        if np.linalg.norm(right) < 1e-9 * max(np.linalg.norm(up), 1e-300):
            # Looking straight along "up": pick any perpendicular so the view stays defined.
            fallback = np.array([0.0, 0.0, -1.0]) if abs(forward[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
            right = np.cross(forward, fallback)
        right /= np.linalg.norm(right)
        true_up = np.cross(right, forward)
        view = np.eye(4)
        view[0, :3], view[1, :3], view[2, :3] = right, true_up, -forward
        view[:3, 3] = -view[:3, :3] @ eye
        return view

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """OpenGL perspective matrix for width/height ``aspect`` (needs near and far)."""
        if self.near is None or self.far is None:
            raise ValueError("near and far planes are not set; use with_clip_planes()")
        f = 1.0 / math.tan(math.radians(self.fov_deg) / 2.0)
        near, far = self.near, self.far
        return np.array(
            [
                [f / aspect, 0.0, 0.0, 0.0],
                [0.0, f, 0.0, 0.0],
                [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection_matrix(aspect) @ self.view_matrix()

    def with_clip_planes(self, bounds: np.ndarray) -> Camera:
        """Fill in unset near/far so that the box ``bounds`` (2 x 3) lies between them."""
        if self.near is not None and self.far is not None:
            return self
        corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]])
        eye_space = (self.view_matrix() @ np.c_[corners, np.ones(8)].T)[:3].T
        depths = -eye_space[:, 2]
        far = max(float(depths.max()) * 1.05, 1e-3)
        near = max(float(depths.min()) * 0.95, far * 1e-4)
        return replace(
            self, near=self.near if self.near is not None else near, far=self.far if self.far is not None else far
        )


def load_cameras(path: str | os.PathLike[str]) -> dict[str, Camera]:
    """Named cameras from a JSON file: ``{"front": {"eye": [x, y, z], "target": [x, y, z],
    "up": [x, y, z], "fov": degrees}, ...}`` (``up`` and ``fov`` optional)."""
    import json

    from extrutool.core.errors import InputError
    from extrutool.core.fileio import readable_file

    p = readable_file(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as error:
        raise InputError(f"not a JSON camera list ({str(error).splitlines()[0][:120]})", p) from None
    if not isinstance(data, dict) or not data:
        raise InputError('cameras must be a JSON object of named views: {"front": {"eye": [...], ...}}', p)

    def number(value: object) -> bool:
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            return False
        try:
            return math.isfinite(float(value))
        except OverflowError:  # an integer with hundreds of digits
            return False

    def vector(value: object) -> bool:
        return isinstance(value, list) and len(value) == 3 and all(number(v) for v in value)

    cameras = {}
    for name, view in data.items():
        if not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", name):
            raise InputError(f"camera name {name!r} must be 1 to 64 letters, digits, '.', '_' or '-'", p)
        if not isinstance(view, dict) or not {"eye", "target"} <= view.keys():
            raise InputError(f"camera {name!r} must be an object with eye and target", p)
        up, fov = view.get("up", list(DEFAULT_UP)), view.get("fov", DEFAULT_FOV_DEG)
        if not (vector(view["eye"]) and vector(view["target"]) and vector(up) and number(fov)):
            raise InputError(f"camera {name!r}: eye, target and up are three numbers each, fov a number", p)
        try:
            cameras[name] = Camera(
                tuple(map(float, view["eye"])), tuple(map(float, view["target"])), tuple(map(float, up)), float(fov)
            )
        except (UsageError, OverflowError) as error:
            raise InputError(f"camera {name!r}: {error}", p) from None
    return cameras


def orbit(
    bounds: np.ndarray,
    count: int,
    aspect: float = 1.0,
    *,
    elevation_deg: float = 30.0,
    fov_deg: float = DEFAULT_FOV_DEG,
    up: tuple[float, float, float] = DEFAULT_UP,
) -> dict[str, Camera]:
    """``count`` cameras evenly round the box ``bounds`` (2 x 3), each framing all of it, named
    ``orbit-000``...; the first looks from the default three-quarter direction's azimuth."""
    if not 1 <= count <= MAX_ORBIT_VIEWS:
        raise UsageError(f"an orbit has 1 to {MAX_ORBIT_VIEWS} views, not {count}")
    centre = bounds.mean(axis=0)
    radius = max(float(np.linalg.norm(bounds[1] - bounds[0])) / 2.0, 1e-6)
    half_fov = math.radians(fov_deg) / 2.0
    half_fov = min(half_fov, math.atan(math.tan(half_fov) * aspect))
    distance = radius / math.sin(half_fov)
    start = math.atan2(DEFAULT_VIEW_DIRECTION[0], DEFAULT_VIEW_DIRECTION[2])
    elevation = math.radians(elevation_deg)
    cameras = {}
    for number in range(count):
        azimuth = start + 2.0 * math.pi * number / count
        direction = np.array(
            [math.sin(azimuth) * math.cos(elevation), math.sin(elevation), math.cos(azimuth) * math.cos(elevation)]
        )
        eye = centre + direction * distance
        cameras[f"orbit-{number:03d}"] = Camera(tuple(map(float, eye)), tuple(map(float, centre)), up, fov_deg)
    return cameras


def frame_bounds(
    bounds: np.ndarray,
    aspect: float = 1.0,
    *,
    eye: tuple[float, float, float] | None = None,
    target: tuple[float, float, float] | None = None,
    up: tuple[float, float, float] = DEFAULT_UP,
    fov_deg: float = DEFAULT_FOV_DEG,
    direction: tuple[float, float, float] = DEFAULT_VIEW_DIRECTION,
) -> Camera:
    """A camera that shows the whole box ``bounds`` (2 x 3); given values are kept as they are.

    Without ``eye`` the camera sits on ``direction`` (unit length) from the target, far enough
    for the bounding sphere to fit both the vertical and the horizontal field of view.
    """
    centre = bounds.mean(axis=0)
    radius = max(float(np.linalg.norm(bounds[1] - bounds[0])) / 2.0, 1e-6)
    aim = centre if target is None else np.asarray(target, np.float64)
    if eye is None:
        half_fov = math.radians(fov_deg) / 2.0
        half_fov = min(half_fov, math.atan(math.tan(half_fov) * aspect))
        distance = radius / math.sin(half_fov) + float(np.linalg.norm(aim - centre))
        eye_point = aim + np.asarray(direction, np.float64) * distance
    else:
        eye_point = np.asarray(eye, np.float64)
    return Camera(tuple(map(float, eye_point)), tuple(map(float, aim)), tuple(map(float, up)), float(fov_deg))


#: Views named after where the camera stands (glTF axes: +Y up, the front faces +Z), each as the
#: direction from the target to the eye and the up direction.
STANDARD_VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "three-quarter": (DEFAULT_VIEW_DIRECTION, DEFAULT_UP),
    "front": ((0.0, 0.0, 1.0), DEFAULT_UP),
    "back": ((0.0, 0.0, -1.0), DEFAULT_UP),
    "right": ((1.0, 0.0, 0.0), DEFAULT_UP),
    "left": ((-1.0, 0.0, 0.0), DEFAULT_UP),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
    "bottom": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
}


def standard_view(name: str, bounds: np.ndarray, aspect: float = 1.0, *, fov_deg: float = DEFAULT_FOV_DEG) -> Camera:
    """One of :data:`STANDARD_VIEWS`, framing the box ``bounds`` (2 x 3)."""
    if name not in STANDARD_VIEWS:
        raise UsageError(f"unknown view {name!r}; the standard views are {', '.join(STANDARD_VIEWS)}")
    direction, up = STANDARD_VIEWS[name]
    return frame_bounds(bounds, aspect, up=up, fov_deg=fov_deg, direction=direction)
