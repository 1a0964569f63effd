"""Preview: render a glTF asset headless and get its RGBA image back.

The renderer always reads glTF, so what it shows is what was shipped: an in-memory
:class:`~extrutool.extrude.apply.ExtrudedAsset` is serialised and parsed back first.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from extrutool.core.camera import STANDARD_VIEWS, Camera, standard_view
from extrutool.core.camera import orbit as orbit_cameras
from extrutool.core.errors import UsageError
from extrutool.core.fileio import GLTF_FILE_SUFFIXES
from extrutool.extrude.apply import ExtrudedAsset, asset_to_glb
from extrutool.gltf.scene import Scene, load_scene
from extrutool.render.options import DEFAULT_FOV_DEG, RenderOptions


def as_scene(asset: Scene | ExtrudedAsset | str | os.PathLike[str]) -> Scene:
    """Load or round-trip ``asset`` into a renderable scene."""
    if isinstance(asset, Scene):
        return asset
    if isinstance(asset, ExtrudedAsset):
        with tempfile.TemporaryDirectory(prefix="extrutool-") as folder:
            path = Path(folder) / "asset.glb"
            path.write_bytes(asset_to_glb(asset))
            return load_scene(path)
    if Path(asset).suffix.lower() not in GLTF_FILE_SUFFIXES:
        raise UsageError("preview renders glTF: give a .glb or .gltf file (make one with 'extrutool apply')", asset)
    return load_scene(asset)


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
    options: RenderOptions | None = None,
    **overrides: Any,
) -> dict[str, np.ndarray]:
    """Render several views of one asset (loaded once, one GL context): named ``cameras``, or an
    ``orbit`` of that many views round it, each with ``options`` (and ``overrides``: see
    :class:`RenderOptions`). Returns the images by view name, in order."""
    if (cameras is None) == (orbit is None):
        raise UsageError("give either named cameras or an orbit count")
    chosen = RenderOptions.of(options, **overrides)
    scene = as_scene(asset)
    if orbit is not None:
        size = chosen.size
        cameras = orbit_cameras(scene.surface_bounds, orbit, size[0] / size[1], fov_deg=chosen.fov_deg, up=chosen.up)
    from extrutool.render.renderer import SceneRenderer

    views = {name: replace(chosen, camera=camera).resolved(scene.surface_bounds) for name, camera in cameras.items()}
    with SceneRenderer(scene) as renderer:  # uploaded once for every view
        return {name: renderer.render(view).image for name, view in views.items()}


def named_views(
    scene: Scene,
    names: str | Sequence[str] | Mapping[str, Camera],
    aspect: float = 1.0,
    *,
    fov_deg: float = DEFAULT_FOV_DEG,
) -> dict[str, Camera]:
    """Cameras by name: the asset's own glTF cameras first, then :data:`~extrutool.core.camera.STANDARD_VIEWS`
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
            views[name] = standard_view(name, scene.surface_bounds, aspect, fov_deg=fov_deg)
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


def preview(
    asset: Scene | ExtrudedAsset | str | os.PathLike[str], options: RenderOptions | None = None, **overrides: Any
) -> np.ndarray:
    """Render ``asset`` (a .glb/.gltf path, a loaded scene or an asset from ``apply``) with
    ``options`` and ``overrides`` (see :class:`RenderOptions`: ``preview(asset, size=(256, 256))``).

    Returns an H x W x 4 uint8 array, row 0 at the top, alpha 0 wherever nothing was hit.
    """
    from extrutool.render.renderer import render_frame

    scene = as_scene(asset)
    return render_frame(scene, RenderOptions.of(options, **overrides).resolved(scene.surface_bounds)).image


def preview_stats(
    asset: Scene | ExtrudedAsset | str | os.PathLike[str], options: RenderOptions | None = None, **overrides: Any
) -> PreviewStats:
    """Render like :func:`preview` (same options) and measure the frame: iterations per covered
    pixel (the view march), and time.

    The frame time is the draw calls until the GPU finished (on llvmpipe, the CPU rasteriser),
    of a second frame: the first carries the driver's one-off shader compilation. It varies
    from run to run, so compare ratios measured side by side.
    """
    from extrutool.render.renderer import SceneRenderer

    overrides.pop("stats", None)  # measured whatever is asked: that is what this function is for
    scene = as_scene(asset)
    chosen = RenderOptions.of(options, **overrides, stats=True).resolved(scene.surface_bounds)
    with SceneRenderer(scene) as renderer:
        renderer.render(chosen)  # warm-up: compiles and first-draw set-up
        frame = renderer.render(chosen)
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
