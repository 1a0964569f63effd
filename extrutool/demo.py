"""The demo: the whole pipeline on the built-in assets, writing a map, a .glb and a preview."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .apply import apply
from .bake import bake
from .builtin import asset_path
from .extrusion_map import save_map
from .gltf_io import save_asset
from .images import write_image
from .preview import preview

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
