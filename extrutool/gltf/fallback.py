"""What viewers without extrutool show: the shape as an alpha mask, and a normal map.

The normal map is the map's top view with its edges rounded: within ``bevel`` texels of the
outline, inside the shape, the normal leans out along the stored gradient (away from the
shape), so a plain glTF viewer lights the shapes' rims as a relief. It follows glTF's
convention: tangent space, +X along +u, +Y up the image (towards -v), +Z out of the surface.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from extrutool.baking.extrusion_map import ExtrusionMap
from extrutool.gltf.extras import FALLBACK_FIELDS

DEFAULT_BEVEL_TEXELS = 4.0

#: The fallback textures' names, and the mark in their ``extras``: extrutool's own preview draws
#: the real extrusion instead, so it leaves out the textures ``apply`` added for other viewers
#: (and the MASK alpha mode the shape mask came with). Assets written before the mark are known
#: by the names.
FALLBACK_NAMES = {"mask": "shape mask", "normals": "shape normals"}
FALLBACK_MARK = {"extrutool": {"fallback": True}}


#: The material slots a fallback texture fills, and their field in the extras' ``fallbacks``.
FALLBACK_SLOT_FIELDS = dict(zip(("base_color", "normal"), FALLBACK_FIELDS, strict=True))


def is_fallback_texture(
    slot: str,
    name: object,
    extras: object,
    *,
    expected_digest: str | None = None,
    digest: Callable[[], str | None] | None = None,
) -> bool:
    """Whether a texture (its ``name`` and ``extras``) in a material's ``slot`` is one of
    extrutool's fallback textures: marked so; or its texels have the digest the material's
    extras give for that slot (``expected_digest``; ``digest`` computes the texture's, called
    only then), which holds where a tool that knows nothing of extrutool dropped the mark; or,
    as assets written before the mark have them, named as the fallback of that slot and
    carrying no extras."""
    ours = extras.get("extrutool") if isinstance(extras, dict) else None
    if isinstance(ours, dict) and ours.get("fallback") is True:
        return True
    if expected_digest is not None and digest is not None and digest() == expected_digest:
        return True
    legacy = {"base_color": FALLBACK_NAMES["mask"], "normal": FALLBACK_NAMES["normals"]}
    # Only the slots apply fills have a fallback name: an unnamed texture elsewhere (most assets
    # name none) must not match the None a slot without one would look up.
    return not extras and slot in legacy and legacy[slot] == name


def shape_mask(extrusion_map: ExtrusionMap) -> np.ndarray:
    """RGBA8, white, opaque where the shape is and transparent elsewhere."""
    mask = np.full((*extrusion_map.shape.shape, 4), 255, np.uint8)
    mask[..., 3] = np.where(extrusion_map.shape, 255, 0)
    return mask


def normal_map(extrusion_map: ExtrusionMap, bevel: float = DEFAULT_BEVEL_TEXELS) -> np.ndarray:
    """RGB8 tangent-space normals of the shapes' tops with rounded rims (see the module)."""
    # OpenCV only here: previews and readers import this module (through apply) without writing maps.
    import cv2

    shape = extrusion_map.shape
    if extrusion_map.tileable:  # distances to the outline wrap round like the map
        pad = int(np.ceil(bevel)) + 1
        inside = cv2.distanceTransform(
            np.pad(shape, pad, mode="wrap").astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
        )[pad:-pad, pad:-pad]
    else:
        inside = cv2.distanceTransform(
            np.pad(shape, 1, mode="edge").astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
        )[1:-1, 1:-1]
    lean = np.where(shape, np.clip(1.0 - (inside - 0.5) / bevel, 0.0, 1.0), 0.0)
    g = extrusion_map.gradient.astype(np.float64)
    normal = np.stack([g[..., 0] * lean, -g[..., 1] * lean, np.ones_like(lean)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    return np.rint((normal * 0.5 + 0.5) * 255.0).astype(np.uint8)
