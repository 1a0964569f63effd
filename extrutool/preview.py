"""Preview: render a glTF asset headless and get its RGBA image back.

The renderer always reads glTF, so what it shows is what was shipped: an in-memory
:class:`~extrutool.gltf_io.ExtrudedAsset` is serialised and parsed back first.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .apply import ExtrudedAsset, asset_to_glb
from .camera import DEFAULT_FOV_DEG, DEFAULT_UP, STANDARD_VIEWS, Camera, frame_bounds, standard_view
from .camera import orbit as orbit_cameras
from .errors import UsageError
from .gltf_io import Scene, load_scene
from .images import MAX_IMAGE_SIDE
from .render import (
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


def default_light(camera: Camera) -> Vector:
    """A light over the viewer's left shoulder: walls facing up-left catch it, others fall in shade."""
    view = camera.view_matrix()
    right, up, backward = view[0, :3], view[1, :3], view[2, :3]
    light = backward + 0.8 * up - 0.6 * right
    return tuple(map(float, light / np.linalg.norm(light)))


def as_scene(asset: Scene | ExtrudedAsset | str | os.PathLike[str]) -> Scene:
    """Load or round-trip ``asset`` into a renderable scene."""
    if isinstance(asset, Scene):
        return asset
    if isinstance(asset, ExtrudedAsset):
        with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
            path = Path(folder) / "asset.glb"
            path.write_bytes(asset_to_glb(asset))
            return load_scene(path)
    return load_scene(asset)


def resolve_camera(
    scene: Scene,
    size: tuple[int, int],
    *,
    camera: Camera | None = None,
    eye: Vector | None = None,
    target: Vector | None = None,
    up: Vector = DEFAULT_UP,
    fov_deg: float = DEFAULT_FOV_DEG,
) -> Camera:
    """The camera a preview uses: ``camera`` as given, or one framing the scene around the values given."""
    if camera is not None:
        return camera
    return frame_bounds(scene.bounds, size[0] / size[1], eye=eye, target=target, up=up, fov_deg=fov_deg)


@dataclass(frozen=True)
class PreviewStats:
    """What a frame cost: march iterations per covered pixel and the frame time, with the
    per-pixel figures behind them."""

    image: np.ndarray
    covered_pixels: int
    mean_iterations: float
    max_iterations: int
    frame_ms: float
    mean_shadow_iterations: float = 0.0  # shadow-march iterations per covered pixel, all lights together
    iterations: np.ndarray | None = None  # H x W view-march iterations per pixel
    hit_depth: np.ndarray | None = None  # H x W, where the ray met the extrusion: 0 on the polygon, 1 at depth

    def as_dict(self) -> dict[str, float | int]:
        """The figures as JSON-ready values (``preview --stats`` prints them)."""
        return {
            "covered_pixels": self.covered_pixels,
            "mean_iterations": round(self.mean_iterations, 3),
            "max_iterations": self.max_iterations,
            "mean_shadow_iterations": round(self.mean_shadow_iterations, 3),
            "frame_ms": round(self.frame_ms, 3),
        }


def preview_views(
    asset: Scene | ExtrudedAsset | str | os.PathLike[str],
    cameras: Mapping[str, Camera] | None = None,
    *,
    orbit: int | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    up: Vector = DEFAULT_UP,
    fov_deg: float = DEFAULT_FOV_DEG,
    light: Vector | Sequence[Vector] | None = None,
    debug: str | None = None,
    shadows: bool = False,
    refine_steps: int = DEFAULT_REFINE_STEPS,
    technique: str = "extrusion",
    wall_normals: str = DEFAULT_WALL_NORMALS,
) -> dict[str, np.ndarray]:
    """Render several views of one asset (loaded once, one GL context): named ``cameras``, or an
    ``orbit`` of that many views round it. Returns the images by view name, in order."""
    if (cameras is None) == (orbit is None):
        raise UsageError("give either named cameras or an orbit count")
    scene = as_scene(asset)
    if orbit is not None:
        cameras = orbit_cameras(scene.bounds, orbit, size[0] / size[1], fov_deg=fov_deg, up=up)
    from .render.renderer import SceneRenderer

    options = {
        "size": size,
        "light": light,
        "debug": debug,
        "shadows": shadows,
        "refine_steps": refine_steps,
        "technique": technique,
        "wall_normals": wall_normals,
    }
    settings = {name: _settings(scene, camera=camera, **options) for name, camera in cameras.items()}
    with SceneRenderer(scene) as renderer:  # uploaded once for every view
        return {name: renderer.render(view).image for name, view in settings.items()}


def named_views(
    scene: Scene,
    names: str | Sequence[str] | Mapping[str, Camera],
    aspect: float = 1.0,
    *,
    fov_deg: float = DEFAULT_FOV_DEG,
) -> dict[str, Camera]:
    """Cameras by name: the asset's own glTF cameras first, then :data:`~extrutool.camera.STANDARD_VIEWS`
    framing the asset (``front``, ``top``, ``three-quarter``...). A mapping is taken as it is."""
    if isinstance(names, Mapping):
        return dict(names)
    wanted = [names] if isinstance(names, str) else list(names)
    if not wanted:
        raise UsageError("name at least one camera")
    views = {}
    for name in wanted:
        if name in scene.cameras:
            views[name] = scene.cameras[name]
        elif name in scene.camera_problems:
            raise UsageError(f"the asset's camera {name!r} {scene.camera_problems[name]}")
        elif name in STANDARD_VIEWS:
            views[name] = standard_view(name, scene.bounds, aspect, fov_deg=fov_deg)
        else:
            own = f"the asset's cameras: {', '.join(scene.cameras)}; " if scene.cameras else "the asset has none; "
            raise UsageError(f"no camera named {name!r} ({own}standard views: {', '.join(STANDARD_VIEWS)})")
    return views


def contact_sheet(images: Mapping[str, np.ndarray], columns: int | None = None) -> np.ndarray:
    """The views side by side in a grid (row-major, in order), transparent between them."""
    tiles = list(images.values())
    if not tiles:
        raise UsageError("a contact sheet needs at least one view")
    height, width = tiles[0].shape[:2]
    columns = columns or math.ceil(math.sqrt(len(tiles)))
    rows = math.ceil(len(tiles) / columns)
    sheet = np.zeros((rows * height, columns * width, 4), np.uint8)
    for number, tile in enumerate(tiles):
        row, column = divmod(number, columns)
        sheet[row * height : (row + 1) * height, column * width : (column + 1) * width] = tile
    return sheet


def _lights(light: Vector | Sequence[Vector] | None, camera: Camera) -> tuple[Vector, ...]:
    """One or several directions towards lights (default: over the viewer's shoulder), checked."""
    if light is None:
        return (default_light(camera),)
    array = np.asarray(light, np.float64)
    lights = array.reshape(1, 3) if array.shape == (3,) else array
    if lights.ndim != 2 or lights.shape[1] != 3 or not 1 <= len(lights) <= MAX_LIGHTS:
        raise UsageError(f"give 1 to {MAX_LIGHTS} light directions of three numbers each")
    if not np.isfinite(lights).all() or (np.linalg.norm(lights, axis=1) == 0).any():
        raise UsageError("light directions must be finite and not zero")
    return tuple(tuple(map(float, row)) for row in lights)


def _settings(
    scene: Scene,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    camera: Camera | None = None,
    eye: Vector | None = None,
    target: Vector | None = None,
    up: Vector = DEFAULT_UP,
    fov_deg: float = DEFAULT_FOV_DEG,
    light: Vector | Sequence[Vector] | None = None,
    debug: str | None = None,
    shadows: bool = False,
    refine_steps: int = DEFAULT_REFINE_STEPS,
    technique: str = "extrusion",
    wall_normals: str = DEFAULT_WALL_NORMALS,
    stats: bool = False,
):
    """The checked frame settings for the preview options."""
    from .render.renderer import RenderSettings

    width, height = int(size[0]), int(size[1])
    if not (1 <= width <= MAX_IMAGE_SIDE and 1 <= height <= MAX_IMAGE_SIDE):
        raise UsageError(f"image size must be between 1x1 and {MAX_IMAGE_SIDE}x{MAX_IMAGE_SIDE}, got {width}x{height}")
    if debug is not None and debug not in DEBUG_VIEWS:
        raise UsageError(f"unknown debug view {debug!r}; choose one of {', '.join(DEBUG_VIEWS)}")
    if not 0 <= int(refine_steps) <= MAX_REFINE_STEPS:
        raise UsageError(f"refinement steps must be 0 to {MAX_REFINE_STEPS}, got {refine_steps}")
    if technique not in TECHNIQUES:
        raise UsageError(f"unknown technique {technique!r}; choose one of {', '.join(TECHNIQUES)}")
    if shadows and technique != "extrusion":
        raise UsageError(f"self-shadowing is extrusion mapping's; {technique} draws without it")
    if wall_normals not in WALL_NORMALS:
        raise UsageError(f"unknown wall normals {wall_normals!r}; choose one of {', '.join(WALL_NORMALS)}")
    if wall_normals != DEFAULT_WALL_NORMALS and technique != "extrusion":
        raise UsageError(
            f"wall normals from the march's texel are extrusion mapping's; {technique} reads them at the hit"
        )
    chosen = resolve_camera(scene, (width, height), camera=camera, eye=eye, target=target, up=up, fov_deg=fov_deg)
    lights = _lights(light, chosen)
    return RenderSettings(
        (width, height), chosen, lights, debug, stats, shadows, int(refine_steps), technique, wall_normals
    )


def _render(asset: Scene | ExtrudedAsset | str | os.PathLike[str], **options: Any):
    from .render.renderer import render_frame

    scene = as_scene(asset)
    return render_frame(scene, _settings(scene, **options))


def preview(
    asset: Scene | ExtrudedAsset | str | os.PathLike[str],
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    camera: Camera | None = None,
    eye: Vector | None = None,
    target: Vector | None = None,
    up: Vector = DEFAULT_UP,
    fov_deg: float = DEFAULT_FOV_DEG,
    light: Vector | Sequence[Vector] | None = None,
    debug: str | None = None,
    shadows: bool = False,
    refine_steps: int = DEFAULT_REFINE_STEPS,
    technique: str = "extrusion",
    wall_normals: str = DEFAULT_WALL_NORMALS,
) -> np.ndarray:
    """Render ``asset`` (a .glb/.gltf path, a loaded scene or an asset from ``apply``).

    Returns an H x W x 4 uint8 array, row 0 at the top, alpha 0 wherever nothing was hit.
    Without a camera the asset frames itself; ``light`` points towards the light (world), or is
    a list of up to eight such directions whose light adds up.
    ``debug`` draws one of :data:`DEBUG_VIEWS` instead of the shading: ``iterations`` (a heat
    map of march steps, white at the step budget), ``normals`` (world normal as RGB),
    ``depth`` (0 on the polygon to 1 at the extrusion depth) or ``uv`` (where the ray met the
    extrusion). ``shadows`` shades walls that the extrusion itself hides from a light.
    ``refine_steps`` bisection steps refine outward hits (0: none). ``technique`` marches with one
    of :data:`TECHNIQUES` instead: the height-field methods the paper compares itself with
    (``relief``, ``pom``, ``cone``, ``relaxed-cone``), for comparison. ``wall_normals`` is one
    of :data:`WALL_NORMALS`: ``bilinear`` (the stored gradient read again, filtered, at the hit)
    or ``texel`` (taken from the texel the march met the wall in: one read fewer per pixel,
    shading constant across each texel's stretch of wall).
    """
    view = {"size": size, "camera": camera, "eye": eye, "target": target, "up": up, "fov_deg": fov_deg}
    effects = {"light": light, "debug": debug, "shadows": shadows, "refine_steps": refine_steps}
    return _render(asset, **view, **effects, technique=technique, wall_normals=wall_normals).image


def preview_stats(asset: Scene | ExtrudedAsset | str | os.PathLike[str], **options: Any) -> PreviewStats:
    """Render like :func:`preview` (same keyword arguments) and measure the frame: iterations
    per covered pixel (the view march), and time.

    The frame time is the draw calls until the GPU finished (on llvmpipe, the CPU rasteriser),
    of a second frame: the first carries the driver's one-off shader compilation. It varies
    from run to run, so compare ratios measured side by side.
    """
    from .render.renderer import SceneRenderer

    scene = as_scene(asset)
    settings = _settings(scene, **options, stats=True)
    with SceneRenderer(scene) as renderer:
        renderer.render(settings)  # warm-up: compiles and first-draw set-up
        frame = renderer.render(settings)
    covered = frame.image[..., 3] == 255  # the iterations view draws misses half transparent
    steps = frame.iterations[covered]
    shadow_steps = frame.shadow_iterations[covered]
    return PreviewStats(
        image=frame.image,
        covered_pixels=int(covered.sum()),
        mean_iterations=float(steps.mean()) if steps.size else 0.0,
        max_iterations=int(steps.max()) if steps.size else 0,
        frame_ms=frame.frame_ms,
        mean_shadow_iterations=float(shadow_steps.mean()) if shadow_steps.size else 0.0,
        iterations=frame.iterations,
        hit_depth=frame.hit_depth,
    )
