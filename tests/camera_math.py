"""Pinhole camera math for the oracles, written from the definitions, sharing no code with
:mod:`extrutool.core.camera`.

The conventions (docs/rendering.md, docs/cli.md): a look-at camera (gluLookAt: it looks from
``eye`` towards ``target``, ``up`` tilts the image's vertical), the OpenGL perspective
(gluPerspective: ``fov_deg`` is the *vertical* field of view, the aspect is width / height,
clip z in [-w, w]), and the viewport mapping NDC [-1, 1] to pixels with row 0 of the image at
the top (the renderer flips GL's bottom-up rows when it writes a PNG) and pixel centres at
integer + 0.5.

The oracles take a camera's parameters (eye, target, up, fov_deg and, where set, near/far)
from whatever object the test passes, never a matrix from the code under test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class CameraParameters(Protocol):
    """What a test's camera must carry (``extrutool.core.camera.Camera`` does)."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov_deg: float


@dataclass(frozen=True)
class Pinhole:
    """A camera's orthonormal basis: ``right``, ``up`` (the image's upward direction) and
    ``forward`` (towards the target), the eye, and the half-extents of the image plane at unit
    distance: ``tan(fov / 2)`` vertically, that times width / height horizontally."""

    eye: np.ndarray
    right: np.ndarray
    up: np.ndarray
    forward: np.ndarray
    half_height: float
    half_width: float


def pinhole(camera: CameraParameters, size: tuple[int, int]) -> Pinhole:
    """The pinhole of ``camera`` for an image of ``size`` (width, height) pixels."""
    eye = np.asarray(camera.eye, np.float64)
    forward = np.asarray(camera.target, np.float64) - eye
    forward /= np.linalg.norm(forward)
    # The image's right is perpendicular to the view and to up; up is then re-made
    # perpendicular to both (gluLookAt), so a tilted up rolls the image.
    up = np.asarray(camera.up, np.float64)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9 * np.linalg.norm(up):
        # Looking straight along up leaves the roll undefined. The renderer then takes its
        # right from -Z (or +Y when the view is near the Z axis) - its own choice, undocumented,
        # repeated here so that a test of that view compares the same roll.
        fallback = np.array([0.0, 0.0, -1.0]) if abs(forward[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        right = np.cross(forward, fallback)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    half_height = math.tan(math.radians(camera.fov_deg) / 2.0)
    width, height = size
    return Pinhole(eye, right, true_up, forward, half_height, half_height * width / height)


def pixel_rays(camera: CameraParameters, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The eye and the unit world direction of the ray through each pixel centre: H x W x 3,
    row 0 at the top of the image."""
    width, height = size
    view = pinhole(camera, size)
    # Pixel centre (column + 0.5, row + 0.5) as a point on the image plane one unit ahead:
    # x from -half_width (left edge) to +half_width, y from +half_height (row 0's top edge) down.
    x = ((np.arange(width) + 0.5) / width * 2.0 - 1.0) * view.half_width
    y = (1.0 - (np.arange(height) + 0.5) / height * 2.0) * view.half_height
    directions = (
        view.forward[None, None, :]
        + x[None, :, None] * view.right[None, None, :]
        + y[:, None, None] * view.up[None, None, :]
    )
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    return view.eye, directions


def pixel_positions(points: np.ndarray, camera: CameraParameters, size: tuple[int, int]) -> np.ndarray:
    """Where world ``points`` (N x 3) land in the image: N x 2 (column, row) in pixel units, so
    that pixel (c, r) covers [c, c + 1) x [r, r + 1); row 0 at the top. Points must be ahead."""
    width, height = size
    view = pinhole(camera, size)
    offset = np.asarray(points, np.float64).reshape(-1, 3) - view.eye
    ahead = offset @ view.forward
    if (ahead <= 0).any():
        raise ValueError("a point lies behind the camera")
    x = offset @ view.right / ahead / view.half_width  # -1 at the left edge, +1 at the right
    y = offset @ view.up / ahead / view.half_height  # +1 at the top edge
    return np.stack([(x + 1.0) / 2.0 * width, (1.0 - y) / 2.0 * height], axis=1)


def clip_transform(camera: CameraParameters, size: tuple[int, int], near: float, far: float) -> np.ndarray:
    """The 4x4 world-to-clip matrix of ``camera`` (gluLookAt then gluPerspective) for a shader,
    row-major (transpose on upload). GL's framebuffer rows run bottom-up: flip them on read-back."""
    view = pinhole(camera, size)
    world_to_eye = np.eye(4)
    world_to_eye[0, :3], world_to_eye[1, :3], world_to_eye[2, :3] = view.right, view.up, -view.forward
    world_to_eye[:3, 3] = -world_to_eye[:3, :3] @ view.eye
    projection = np.zeros((4, 4))
    projection[0, 0] = 1.0 / view.half_width
    projection[1, 1] = 1.0 / view.half_height
    projection[2, 2] = -(far + near) / (far - near)
    projection[2, 3] = -2.0 * far * near / (far - near)
    projection[3, 2] = -1.0
    return projection @ world_to_eye


def clip_planes(camera: CameraParameters, points: np.ndarray) -> tuple[float, float]:
    """The test's near and far planes where its camera sets them, else planes that hold every
    one of the world ``points`` (N x 3) with room to spare."""
    near, far = getattr(camera, "near", None), getattr(camera, "far", None)
    if near is not None and far is not None:
        return float(near), float(far)
    eye = np.asarray(camera.eye, np.float64)
    forward = np.asarray(camera.target, np.float64) - eye
    forward /= np.linalg.norm(forward)
    ahead = (np.asarray(points, np.float64).reshape(-1, 3) - eye) @ forward
    if ahead.size == 0:
        return 0.01, 100.0  # nothing to draw: any planes do
    far_plane = max(float(ahead.max()) * 1.5, 1e-3)
    near_plane = max(float(ahead.min()) * 0.5, far_plane * 1e-4)
    return (float(near) if near is not None else near_plane), (float(far) if far is not None else far_plane)
