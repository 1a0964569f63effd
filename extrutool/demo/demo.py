"""The demo: the whole pipeline on the built-in assets, writing a map, a .glb and a preview;
and the paper's figures from the same shapes."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from extrutool.baking.bake import bake
from extrutool.baking.extrusion_map import ExtrusionMap, save_map
from extrutool.core.camera import Camera
from extrutool.core.images import write_image
from extrutool.demo.builtin import asset_path, quad
from extrutool.extrude.apply import ExtrudedAsset, apply, save_asset
from extrutool.render.features import TECHNIQUES
from extrutool.render.preview import contact_sheet, preview

DEMO_DEPTH = 0.08  # metres, on the built-in 1 m crate
DEMO_SIZE = (640, 640)


@dataclass(frozen=True)
class DemoOutputs:
    extrusion_map: Path
    asset: Path
    preview: Path


def run_demo(out_dir: str | os.PathLike[str] = "extrutool-demo") -> DemoOutputs:
    """Bake ``shapes.png``, apply it to ``crate.obj`` and render the written .glb."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    outputs = DemoOutputs(folder / "shapes-map.png", folder / "crate.glb", folder / "crate.png")
    extrusion_map = bake(asset_path("shapes.png"))
    save_map(extrusion_map, outputs.extrusion_map)
    save_asset(apply(asset_path("crate.obj"), extrusion_map, depth=DEMO_DEPTH, name="crate"), outputs.asset)
    write_image(preview(outputs.asset, size=DEMO_SIZE), outputs.preview)
    return outputs


FIGURE_SIZE = (320, 320)
FIGURE_DEPTHS = (0.02, 0.05, 0.12)  # metres, on a 1 m plane
FIGURE_OUTWARD = (0.0, 2.0, 4.0, 8.0)  # texels


def _channel_views(extrusion_map: ExtrusionMap, size: tuple[int, int]) -> dict[str, np.ndarray]:
    """The map's channels as opaque images (the paper's Figure 1, top), resized by nearest texel."""
    rgba = extrusion_map.to_rgba(8)
    rows = np.arange(size[1]) * rgba.shape[0] // size[1]
    cols = np.arange(size[0]) * rgba.shape[1] // size[0]
    texels = rgba[rows][:, cols]
    opaque = np.full((*texels.shape[:2], 1), 255, np.uint8)
    grey = lambda channel: np.concatenate([np.repeat(channel[..., None], 3, axis=-1), opaque], axis=-1)  # noqa: E731
    zero = np.zeros((*texels.shape[:2], 1), np.uint8)
    return {
        "shape (A)": grey(texels[..., 3]),
        "distance (B)": grey(texels[..., 2]),
        "gradient (R, G)": np.concatenate([texels[..., :2], zero, opaque], axis=-1),
    }


FIGURE_CAMERA = Camera((0.0, -1.1, 1.45), (0.0, -0.05, 0.0), (0.0, 1.0, 0.0), fov_deg=40.0)


@dataclass(frozen=True)
class FigureScene:
    """One panel of the paper's figures: a plane extruded with the built-in shapes, and how to render it."""

    name: str
    asset: ExtrudedAsset
    options: dict  # preview options (technique, debug)


def _figure_specs() -> list[tuple[str, float, float, dict]]:
    """(name, depth, outward, preview options) of every figure scene."""
    middle = FIGURE_DEPTHS[1]
    specs = [(f"depth-{d:g}", d, 0.0, {}) for d in FIGURE_DEPTHS]
    specs.append(("iterations", middle, 0.0, {"debug": "iterations"}))
    specs += [(f"outward-{e:g}", middle, e, {}) for e in FIGURE_OUTWARD if e > 0]
    specs += [(f"technique-{t}", middle, 0.0, {"technique": t}) for t in TECHNIQUES if t != "extrusion"]
    return specs


#: The names of :func:`figure_scenes`, known without building them (for test parametrisation).
FIGURE_SCENE_NAMES = tuple(spec[0] for spec in _figure_specs())


def figure_scenes(extrusion_map: ExtrusionMap | None = None, *, depth_scale: float = 1.0) -> dict[str, FigureScene]:
    """The figures' scenes by name: three depths (Figure 1), the iterations view (Figure 3),
    outward widths (Figure 4) and the other techniques (Figure 5), all for :data:`FIGURE_CAMERA`.
    ``depth_scale`` deepens every extrusion (to test that a golden comparison notices)."""
    extrusion_map = extrusion_map if extrusion_map is not None else bake(asset_path("shapes.png"))
    plane = quad(1.0, 1.0)
    assets: dict[tuple[float, float], ExtrudedAsset] = {}
    scenes = {}
    for name, depth, outward, options in _figure_specs():
        if (depth, outward) not in assets:
            assets[depth, outward] = apply(
                plane, extrusion_map, depth=depth * depth_scale, outward=outward, max_steps=30
            )
        scenes[name] = FigureScene(name, assets[depth, outward], options)
    return scenes


def run_figures(out_dir: str | os.PathLike[str] = "extrutool-demo") -> list[Path]:
    """The paper's Figures 1, 3 and 4 from the built-in shapes, one contact sheet each:
    the map's channels and a plane extruded at three depths; the march's iterations beside the
    shading; outward extrusion growing and rounding the shapes."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    extrusion_map = bake(asset_path("shapes.png"))
    view = {"size": FIGURE_SIZE, "camera": FIGURE_CAMERA}
    scenes = figure_scenes(extrusion_map)
    shown = {
        name: preview(scene.asset, **view, **scene.options)
        for name, scene in scenes.items()
        if not name.startswith("technique-")  # Figure 5 is bench render's
    }
    figure_1 = _channel_views(extrusion_map, FIGURE_SIZE) | {
        f"depth {d:g} m": shown[f"depth-{d:g}"] for d in FIGURE_DEPTHS
    }
    figure_3 = {"shading": shown[f"depth-{FIGURE_DEPTHS[1]:g}"], "iterations": shown["iterations"]}
    figure_4 = {
        f"outward {e:g}": shown[f"outward-{e:g}"] if e > 0 else shown[f"depth-{FIGURE_DEPTHS[1]:g}"]
        for e in FIGURE_OUTWARD
    }
    written = []
    for name, views, columns in (("figure-1", figure_1, 3), ("figure-3", figure_3, 2), ("figure-4", figure_4, 4)):
        written.append(write_image(contact_sheet(views, columns), folder / f"{name}.png"))
    return written
