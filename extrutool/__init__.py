"""extrutool: per-pixel extrusion mapping (Halli et al.) as an asset toolchain.

The library API, in pipeline order::

    emap = extrutool.bake("shape.png")                       # image -> extrusion map
    extrutool.save_map(emap, "map.png")
    asset = extrutool.apply("crate.obj", emap, depth=0.05)    # map + mesh -> asset
    extrutool.save_asset(asset, "crate.glb")                  # asset -> glTF 2.0 binary
    rgba = extrutool.preview("crate.glb", size=(512, 512))    # glTF -> H x W x 4 uint8
"""

__version__ = "0.1.0"

import os as _os
from pathlib import Path as _Path

# numba caches compiled kernels beside their source by default, which for an installed package
# means inside site-packages: files pip does not know of, left behind as a namespace package that
# shadows a later editable install. Keep them in the user's cache instead.
_os.environ.setdefault(
    "NUMBA_CACHE_DIR",
    str(_Path(_os.environ.get("XDG_CACHE_HOME") or _Path.home() / ".cache") / "extrutool" / "numba"),
)

from .apply import ExtrudedAsset, apply, asset_to_glb, save_asset
from .atlas import MapAtlas, load_atlas, pack_atlas, save_atlas
from .bake import bake, shape_mask
from .camera import Camera, frame_bounds, orbit
from .document import Document, load_document
from .errors import ExtrutoolError, ExtrutoolWarning, InputError, UsageError
from .extrusion_map import ExtrusionMap, load_map, save_map
from .gltf_io import Scene, load_scene
from .material import ExtrusionMaterial
from .mesh import SurfaceMesh, load_mesh, surface_mesh
from .preview import PreviewStats, contact_sheet, preview, preview_stats, preview_views
from .unwrap import UnwrapOptions, unwrap_document
from .validate import validate

__all__ = [
    "Camera",
    "Document",
    "ExtrudedAsset",
    "ExtrusionMap",
    "ExtrusionMaterial",
    "ExtrutoolError",
    "ExtrutoolWarning",
    "InputError",
    "MapAtlas",
    "PreviewStats",
    "Scene",
    "SurfaceMesh",
    "UnwrapOptions",
    "UsageError",
    "apply",
    "asset_to_glb",
    "bake",
    "contact_sheet",
    "frame_bounds",
    "load_atlas",
    "load_document",
    "load_map",
    "load_mesh",
    "load_scene",
    "orbit",
    "pack_atlas",
    "preview",
    "preview_stats",
    "preview_views",
    "save_asset",
    "save_atlas",
    "save_map",
    "shape_mask",
    "surface_mesh",
    "unwrap_document",
    "validate",
]
