"""Several extrusion maps packed as tiles of one texture, so a web asset carries one image.

Each tile is baked on its own (its distances know nothing of its neighbours, so none bleed
across a border) and padded by replicating its edge texels ``padding`` times, so that the
bilinear and mip-mapped reads of other viewers' fallback textures near a tile's edge see the
tile's own texels. Materials address their tile through ``KHR_texture_transform`` (offset and
scale) on the fallback textures and ``mapRegion`` in the extrutool extras. The file is one RGBA
image with ``extrutool:atlas`` metadata (JSON: the padding and each tile's region, in texels,
and the metadata its map would carry alone).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from extrutool.baking.extrusion_map import DISTANCE_METHODS, ExtrusionMap, bits_for_path, map_from_rgba
from extrutool.core.errors import InputError, UsageError
from extrutool.core.images import read_image, write_image

ATLAS_KEY = "extrutool:atlas"
DEFAULT_ATLAS_PADDING = 4
MAX_ATLAS_PADDING = 64
Region = tuple[int, int, int, int]  # x, y, width, height in texels of the atlas


@dataclass(frozen=True)
class MapAtlas:
    """Named maps and where each sits in the atlas texture (its interior, without padding)."""

    maps: Mapping[str, ExtrusionMap]
    regions: Mapping[str, Region]
    size: tuple[int, int]  # atlas width, height in texels
    padding: int = DEFAULT_ATLAS_PADDING

    def pack(self, tiles: Mapping[str, np.ndarray]) -> np.ndarray:
        """Place per-tile images (H x W x C, one per map, at each map's size) into one atlas
        image, each padded by repeating its edge texels."""
        first = next(iter(tiles.values()))
        width, height = self.size
        atlas = np.zeros((height, width, *first.shape[2:]), first.dtype)
        p = self.padding
        for name, (x, y, w, h) in self.regions.items():
            padded = np.pad(tiles[name], [(p, p), (p, p)] + [(0, 0)] * (first.ndim - 2), mode="edge")
            atlas[y - p : y + h + p, x - p : x + w + p] = padded
        return atlas

    def rgba(self, bits: int = 8) -> np.ndarray:
        """The atlas of the maps' RGBA layouts."""
        return self.pack({name: emap.to_rgba(bits) for name, emap in self.maps.items()})

    def metadata(self) -> dict[str, str]:
        tiles = {}
        for name, emap in self.maps.items():
            tiles[name] = {
                "region": list(self.regions[name]),
                "maxDistance": float(emap.max_distance),
                "tileable": bool(emap.tileable),
                "distanceMethod": emap.distance_method,
            }
        return {ATLAS_KEY: json.dumps({"version": 1, "padding": self.padding, "tiles": tiles})}

    def transform(self, name: str) -> tuple[list[float], list[float]]:
        """KHR_texture_transform (offset, scale) that takes a material's UV square to its tile."""
        x, y, w, h = self.regions[name]
        width, height = self.size
        return [x / width, y / height], [w / width, h / height]


def pack_atlas(maps: Mapping[str, ExtrusionMap], padding: int = DEFAULT_ATLAS_PADDING) -> MapAtlas:
    """Shelf-pack ``maps`` (tallest first, rows no wider than a square's side) into one atlas."""
    if not maps:
        raise UsageError("an atlas needs at least one map")
    _check_padding(padding)
    cells = {name: (emap.size[0] + 2 * padding, emap.size[1] + 2 * padding) for name, emap in maps.items()}
    row_width = max(max(w for w, _ in cells.values()), math.ceil(math.sqrt(sum(w * h for w, h in cells.values()))))
    regions: dict[str, Region] = {}
    x = y = row_height = 0
    for name in sorted(cells, key=lambda n: (-cells[n][1], n)):
        w, h = cells[name]
        if x + w > row_width:
            x, y, row_height = 0, y + row_height, 0
        regions[name] = (x + padding, y + padding, maps[name].size[0], maps[name].size[1])
        x += w
        row_height = max(row_height, h)
    size = (max(r[0] + r[2] + padding for r in regions.values()), y + row_height)
    return MapAtlas(dict(maps), {name: regions[name] for name in maps}, size, padding)


def bake_atlas(
    shapes: Sequence[str | os.PathLike[str]], *, padding: int = DEFAULT_ATLAS_PADDING, **bake_options: Any
) -> MapAtlas:
    """Bake each shape image (:func:`~extrutool.baking.bake.bake` with ``bake_options``) and pack
    the maps into one atlas, each tile named by its file's stem (``panel.png`` is tile ``panel``).

    Two files of one stem would be one tile, and a tile's distances stop at its border, so it
    cannot repeat: both are refused before anything is baked.
    """
    names = [Path(shape).stem for shape in shapes]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise UsageError(f"atlas tiles are named by file: {', '.join(repeated)} given twice")
    if bake_options.get("tileable"):
        raise UsageError("tileable maps go with one shape: an atlas tile cannot repeat")
    if not names:
        raise UsageError("an atlas needs at least one map")
    _check_padding(padding)
    from extrutool.baking.bake import bake  # the kernels: loaded only to bake

    return pack_atlas({name: bake(shape, **bake_options) for name, shape in zip(names, shapes, strict=True)}, padding)


def _check_padding(padding: int) -> None:
    if not 0 <= padding <= MAX_ATLAS_PADDING:
        raise UsageError(f"atlas padding must be 0 to {MAX_ATLAS_PADDING} texels, got {padding}")


def save_atlas(atlas: MapAtlas, path: str | os.PathLike[str], bits: int | None = None) -> Path:
    """Write the atlas as one image (8-bit PNG by default) with its layout in the metadata."""
    return write_image(atlas.rgba(bits_for_path(path, bits)), path, atlas.metadata())


def is_atlas_metadata(metadata: Mapping[str, str]) -> bool:
    return ATLAS_KEY in metadata


def load_atlas(path: str | os.PathLike[str]) -> MapAtlas:
    """Read an atlas written by :func:`save_atlas`; every tile comes back as its own map."""
    image = read_image(path)
    return atlas_from_image(image.pixels, image.metadata, path, image.bits)


def atlas_from_image(pixels: np.ndarray, metadata: Mapping[str, str], origin, bits: int) -> MapAtlas:
    def fail(problem: str) -> InputError:
        return InputError(f"atlas: {problem}", origin)

    try:
        layout = json.loads(metadata[ATLAS_KEY])
        padding, tiles = int(layout["padding"]), dict(layout["tiles"])
    except (KeyError, TypeError, ValueError, json.JSONDecodeError):
        raise fail(f"{ATLAS_KEY} metadata is not a valid layout") from None
    if layout.get("version") != 1:
        raise fail(f"layout version {layout.get('version')!r} is not supported (this reads 1)")
    height, width = pixels.shape[:2]
    maps, regions = {}, {}
    for name, tile in tiles.items():
        region = tile.get("region") if isinstance(tile, dict) else None
        if not (isinstance(region, list) and len(region) == 4 and all(isinstance(v, int) and v >= 0 for v in region)):
            raise fail(f"tile {name!r}: region must be four non-negative integers")
        x, y, w, h = region
        if w == 0 or h == 0 or x + w > width or y + h > height:
            raise fail(f"tile {name!r}: region {region} lies outside the {width}x{height} image")
        if tile.get("distanceMethod") not in DISTANCE_METHODS:
            raise fail(f"tile {name!r}: unknown distance method {tile.get('distanceMethod')!r}")
        tile_metadata = {
            "extrutool:maxDistance": repr(tile.get("maxDistance")),
            "extrutool:tileable": "true" if tile.get("tileable") else "false",
            "extrutool:distanceMethod": tile["distanceMethod"],
        }
        maps[name] = map_from_rgba(pixels[y : y + h, x : x + w], tile_metadata, origin, bits)
        regions[name] = (x, y, w, h)
    if not maps:
        raise fail("it has no tiles")
    return MapAtlas(maps, regions, (width, height), padding)
