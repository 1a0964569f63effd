"""extrutool: per-pixel extrusion mapping (Halli et al.) as an asset toolchain.

The library API, in pipeline order::

    emap = extrutool.bake("shape.png")                       # image -> extrusion map
    extrutool.save_map(emap, "map.png")
    asset = extrutool.apply("crate.obj", emap, depth=0.05)    # map + mesh -> asset
    extrutool.save_asset(asset, "crate.glb")                  # asset -> glTF 2.0 binary
    rgba = extrutool.preview("crate.glb", size=(512, 512))    # glTF -> H x W x 4 uint8

Every name below is loaded on first use (PEP 562), so ``import extrutool`` costs no numba,
OpenCV, OpenImageIO, trimesh or moderngl: a command or script pays only for the steps it runs.
"""

from __future__ import annotations

import importlib
import os as _os
from pathlib import Path as _Path
from typing import TYPE_CHECKING, Any

from extrutool._version import __version__

# numba caches compiled kernels beside their source by default, which for an installed package
# means inside site-packages: files pip does not know of, left behind as a namespace package that
# shadows a later editable install. Keep them in the user's cache instead.
_os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    str(_Path(_os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache") / "extrutool" / "numba"),
)

#: Public name -> the module that defines it.
_API = {
    "ExtrudedAsset": "extrutool.extrude.apply",
    "apply": "extrutool.extrude.apply",
    "asset_to_glb": "extrutool.extrude.apply",
    "save_asset": "extrutool.extrude.apply",
    "MapAtlas": "extrutool.baking.atlas",
    "bake_atlas": "extrutool.baking.atlas",
    "load_atlas": "extrutool.baking.atlas",
    "pack_atlas": "extrutool.baking.atlas",
    "save_atlas": "extrutool.baking.atlas",
    "bake": "extrutool.baking.bake",
    "shape_mask": "extrutool.baking.bake",
    "ExtrusionMap": "extrutool.baking.extrusion_map",
    "load_map": "extrutool.baking.extrusion_map",
    "save_map": "extrutool.baking.extrusion_map",
    "Camera": "extrutool.core.camera",
    "frame_bounds": "extrutool.core.camera",
    "orbit": "extrutool.core.camera",
    "ExtrutoolError": "extrutool.core.errors",
    "ExtrutoolWarning": "extrutool.core.errors",
    "InputError": "extrutool.core.errors",
    "UsageError": "extrutool.core.errors",
    "Document": "extrutool.gltf.document",
    "load_document": "extrutool.gltf.document",
    "Scene": "extrutool.gltf.scene",
    "load_scene": "extrutool.gltf.scene",
    "ExtrusionMaterial": "extrutool.gltf.extras",
    "SurfaceMesh": "extrutool.gltf.mesh",
    "load_mesh": "extrutool.gltf.mesh",
    "surface_mesh": "extrutool.gltf.mesh",
    "validate": "extrutool.gltf.validate",
    "gltf_transform": "extrutool.gltf.transform",
    "MapLinkWarning": "extrutool.gltf.identity",
    "UnwrapOptions": "extrutool.unwrap.options",
    "unwrap_document": "extrutool.unwrap.unwrap",
    "RenderOptions": "extrutool.render.options",
    "PreviewStats": "extrutool.render.preview",
    "contact_sheet": "extrutool.render.preview",
    "preview": "extrutool.render.preview",
    "preview_stats": "extrutool.render.preview",
    "preview_views": "extrutool.render.preview",
}

__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'extrutool' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # found once; later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})


if TYPE_CHECKING:  # for type checkers and editors: the same names, imported eagerly
    from extrutool.baking.atlas import MapAtlas, bake_atlas, load_atlas, pack_atlas, save_atlas
    from extrutool.baking.bake import bake, shape_mask
    from extrutool.baking.extrusion_map import ExtrusionMap, load_map, save_map
    from extrutool.core.camera import Camera, frame_bounds, orbit
    from extrutool.core.errors import ExtrutoolError, ExtrutoolWarning, InputError, UsageError
    from extrutool.extrude.apply import ExtrudedAsset, apply, asset_to_glb, save_asset
    from extrutool.gltf.document import Document, load_document
    from extrutool.gltf.extras import ExtrusionMaterial
    from extrutool.gltf.identity import MapLinkWarning
    from extrutool.gltf.mesh import SurfaceMesh, load_mesh, surface_mesh
    from extrutool.gltf.scene import Scene, load_scene
    from extrutool.gltf.transform import gltf_transform
    from extrutool.gltf.validate import validate
    from extrutool.render.options import RenderOptions
    from extrutool.render.preview import PreviewStats, contact_sheet, preview, preview_stats, preview_views
    from extrutool.unwrap.options import UnwrapOptions
    from extrutool.unwrap.unwrap import unwrap_document
