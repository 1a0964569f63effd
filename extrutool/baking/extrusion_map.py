"""The extrusion map: the paper's single RGBA texture, its metadata, and its files.

Layout (DESIGN.md): A is the shape (1 inside), B the Euclidean distance to the shape in texels
divided by ``max_distance`` and clamped to 1 (0 inside), R and G the unit gradient of the
distance field remapped from [-1, 1] to [0, 1]. Image row 0 is v = 0. Stored distances are
quantised *down*, so a march that trusts the stored value never oversteps.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from extrutool.core.errors import InputError, UsageError
from extrutool.core.images import read_image, write_image

#: Version of the metadata written into map files (``extrutool:version``).
MAP_FORMAT_VERSION = 1

#: How the B channel was computed (see extrutool.baking.distance): "exact", the exact Euclidean
#: distance between texel centres; "4sed", the paper's Danielsson approximation of it;
#: "subpixel", the distance to the anti-aliased outline itself.
DISTANCE_METHODS = ("exact", "4sed", "subpixel")

#: How much a stored distance may exceed the distance the renderer's bound assumes (texel
#: centre to the nearest shape texel's centre), in texels, by method: what the renderer
#: subtracts on top of its geometric margin. 4SED's worst overestimate is 6 - 4 sqrt 2 = 0.343
#: (Danielsson's (6, 0)-versus-(4, 4) configuration; no worse one found in 500k random and
#: hill-climbed masks); sub-pixel distances exceed the centre distance by at most 0.16 texel
#: (thin anti-aliased lines; tests/test_distance.py checks both).
DISTANCE_SLACK = {"exact": 0.0, "4sed": 0.5, "subpixel": 0.25}

#: Bit depths a map can be stored at, by file suffix.
PNG_BITS = (8, 16)
_DTYPES = {8: np.dtype(np.uint8), 16: np.dtype(np.uint16), 32: np.dtype(np.float32)}


@dataclass(frozen=True)
class ExtrusionMap:
    """An extrusion map held as float channels plus the metadata a renderer needs.

    ``shape`` is boolean (H x W); ``distance`` is in texels (0 inside, at most ``max_distance``
    once stored); ``gradient`` is H x W x 2, unit length, x along +u (columns) and y along +v
    (rows), pointing away from the shape.
    """

    shape: np.ndarray
    distance: np.ndarray
    gradient: np.ndarray
    max_distance: float
    tileable: bool = False
    distance_method: str = "exact"
    #: Whether the shape is the complement of the image it was baked from (``bake --invert``):
    #: on a material with a floor, the image's shapes are engraved instead of embossed.
    inverted: bool = False
    #: The exact pixels this map was read from, if any: writing it again at the same bit depth
    #: gives back those levels instead of re-quantising decoded floats.
    stored_rgba: np.ndarray | None = field(default=None, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.shape.ndim != 2 or self.distance.shape != self.shape.shape:
            raise ValueError("shape and distance must be 2-D arrays of the same size")
        if self.gradient.shape != (*self.shape.shape, 2):
            raise ValueError("gradient must be H x W x 2")
        if not (math.isfinite(self.max_distance) and self.max_distance > 0):
            raise ValueError(f"max_distance must be a positive number, got {self.max_distance}")

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in texels."""
        return self.shape.shape[1], self.shape.shape[0]

    def metadata(self) -> dict[str, str]:
        """The key/value metadata stored in the map's file."""
        width, height = self.size
        return {
            "extrutool:version": str(MAP_FORMAT_VERSION),
            "extrutool:maxDistance": repr(float(self.max_distance)),
            "extrutool:tileable": "true" if self.tileable else "false",
            "extrutool:distanceMethod": self.distance_method,
            "extrutool:size": f"{width}x{height}",
            # Only when set, so maps baked without --invert keep their bytes (and older readers,
            # which ignore unknown keys anyway, see nothing new).
            **({"extrutool:inverted": "true"} if self.inverted else {}),
        }

    def to_rgba(self, bits: int = 8) -> np.ndarray:
        """Pack into the paper's RGBA layout as uint8 (bits=8), uint16 (16) or float32 (32)."""
        if self.stored_rgba is not None and self.stored_rgba.dtype == _DTYPES.get(bits):
            return self.stored_rgba.copy()
        if bits == 32:
            rgba = np.empty((*self.shape.shape, 4), np.float32)
            rgba[..., 0:2] = np.clip(self.gradient * 0.5 + 0.5, 0.0, 1.0)
            rgba[..., 2] = np.clip(self.distance / np.float32(self.max_distance), 0.0, 1.0)
            rgba[..., 3] = self.shape
            return rgba
        if bits not in PNG_BITS:
            raise ValueError(f"bits must be 8, 16 or 32, got {bits}")
        from extrutool.baking.kernels import pack  # compiled; loaded only when a map is packed

        rgba = np.empty((*self.shape.shape, 4), _DTYPES[bits])
        # Distances round *down*: a stored value never exceeds the true distance, so a march that
        # trusts it cannot step through a wall.
        pack(self.distance, self.gradient, self.shape, float(self.max_distance), rgba)
        return rgba


def map_from_rgba(
    rgba: np.ndarray, metadata: dict[str, str], origin: str | os.PathLike[str], bits: int = 32
) -> ExtrusionMap:
    """Rebuild a map from its RGBA pixels (floats in [0, 1]), file metadata and bit depth."""
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        channels = 1 if rgba.ndim == 2 else rgba.shape[2]
        raise InputError(f"an extrusion map has 4 channels (RGBA), this image has {channels}", origin)
    max_distance = parse_max_distance(metadata.get("extrutool:maxDistance"), origin)
    version = metadata.get("extrutool:version", str(MAP_FORMAT_VERSION))
    if version != str(MAP_FORMAT_VERSION):
        raise InputError(
            f"extrusion map format version {version} is not supported (this is {MAP_FORMAT_VERSION})", origin
        )
    method = metadata.get("extrutool:distanceMethod", "exact")
    if method not in DISTANCE_METHODS:
        raise InputError(f"unknown distance method {method!r} in map metadata", origin)
    gradient = rgba[..., 0:2].astype(np.float32) * 2.0 - 1.0
    length = np.linalg.norm(gradient, axis=-1, keepdims=True)
    gradient = np.where(length > 1e-6, gradient / np.maximum(length, 1e-6), np.float32([1.0, 0.0]))
    extrusion_map = ExtrusionMap(
        shape=rgba[..., 3] >= 0.5,
        distance=_stored_fraction(rgba[..., 2], bits) * max_distance,
        gradient=gradient.astype(np.float32),
        max_distance=max_distance,
        tileable=metadata.get("extrutool:tileable", "false").lower() == "true",
        distance_method=method,
        inverted=_flag(metadata, "extrutool:inverted", origin),
    )
    # Not an init field, so dataclasses.replace() (new parameters, new pixels) drops it.
    object.__setattr__(extrusion_map, "stored_rgba", _stored_pixels(rgba, bits))
    return extrusion_map


def _flag(metadata: dict[str, str], key: str, origin: str | os.PathLike[str]) -> bool:
    text = metadata.get(key, "false")
    if text.lower() not in ("true", "false"):
        raise InputError(f"invalid {key} {text!r}: must be true or false", origin)
    return text.lower() == "true"


def _stored_pixels(rgba: np.ndarray, bits: int) -> np.ndarray:
    if bits in PNG_BITS:
        return np.rint(rgba.astype(np.float64) * ((1 << bits) - 1)).astype(_DTYPES[bits])
    return rgba.astype(np.float32)


def _stored_fraction(channel: np.ndarray, bits: int) -> np.ndarray:
    """An integer channel's exact levels as float64 fractions (float32 decoding blurs them)."""
    if bits in PNG_BITS:
        top = (1 << bits) - 1
        return np.rint(channel.astype(np.float64) * top) / top
    return channel.astype(np.float64)


def parse_max_distance(text: str | None, origin: str | os.PathLike[str]) -> float:
    """Parse and check the ``maxDistance`` a map file carries."""
    if text is None:
        raise InputError(
            "not an extrutool extrusion map (no extrutool:maxDistance metadata); make one with 'extrutool bake'", origin
        )
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"invalid extrutool:maxDistance {text!r}", origin) from None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"invalid extrutool:maxDistance {text!r}: must be a positive number", origin)
    return value


def bits_for_path(path: str | os.PathLike[str], bits: int | None) -> int:
    """Choose the storage precision from the file suffix and an optional request."""
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        chosen = 8 if bits is None else bits
        if chosen not in PNG_BITS:
            raise UsageError(f"PNG maps hold 8 or 16 bits per channel, not {chosen}", path)
        return chosen
    if suffix == ".exr":
        if bits not in (None, 32):
            raise UsageError("EXR maps are stored as 32-bit float", path)
        return 32
    raise UsageError("extrusion maps are written as .png (8 or 16 bit) or .exr (float)", path)


def save_map(extrusion_map: ExtrusionMap, path: str | os.PathLike[str], bits: int | None = None) -> Path:
    """Write the map atomically: 8-bit PNG by default, 16-bit PNG, or float EXR."""
    chosen = bits_for_path(path, bits)
    return write_image(extrusion_map.to_rgba(chosen), path, extrusion_map.metadata())


def load_map(path: str | os.PathLike[str]) -> ExtrusionMap:
    """Read a map written by :func:`save_map` (or any RGBA image carrying the metadata)."""
    image = read_image(path)
    if "extrutool:atlas" in image.metadata:
        raise InputError("this is an atlas of several maps: read it with load_atlas (apply --material NAME=TILE)", path)
    return map_from_rgba(image.pixels, image.metadata, path, image.bits)
