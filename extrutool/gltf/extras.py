"""The extrusion material: its parameters and their versioned schema in glTF ``extras``.

Written under ``material.extras["extrutool"]``; the schema is in docs/format.md. Reading validates
every field, so an asset from a newer tool or a hand-edited file fails with a clear message
instead of rendering garbage.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from extrutool.baking.extrusion_map import DISTANCE_METHODS
from extrutool.core.errors import InputError, UsageError
from extrutool.core.march import DEFAULT_MAX_STEPS, MAX_STEPS_LIMIT
from extrutool.gltf.identity import DIGEST_ALGORITHM, is_digest

EXTRAS_KEY = "extrutool"
#: The names ``apply`` gives the textures of the maps the extras link to (by link field).
MAP_TEXTURE_NAMES = {"extrusionMap": "extrusion map", "chartMap": "chart map"}
#: The material fields ``apply`` may fill with a fallback texture for plain viewers, as the
#: ``fallbacks`` object of the extras names them.
FALLBACK_FIELDS = ("baseColorTexture", "normalTexture")
#: Version 1; version 2 adds ``mapRegion`` (a tile of an atlas texture); version 3 adds ``floor``
#: and ``chartMap``. Each is written only by materials that use what it adds, so assets without
#: atlases, floors and chart maps stay readable by older readers.
SCHEMA_VERSION = 1
ATLAS_SCHEMA_VERSION = 2
FLOOR_SCHEMA_VERSION = 3
READABLE_VERSIONS = (SCHEMA_VERSION, ATLAS_SCHEMA_VERSION, FLOOR_SCHEMA_VERSION)
#: Which materials ``apply`` gives a chart map (``chartMap``): "auto" those whose UV set is an
#: atlas of non-overlapping charts, "on" every one (an error where it is not an atlas), "off" none.
CHART_MODES = ("auto", "on", "off")
DEFAULT_CHARTS = "auto"
#: Base colour (linear RGBA) of the material ``apply`` makes for surfaces without one (a mid grey:
#: linear 0.5 is sRGB 188).
DEFAULT_BASE_COLOR = (0.5, 0.5, 0.5, 1.0)
#: Roughness of a new extrusion material (a dielectric, metallic 0): matte, with a soft sheen.
DEFAULT_ROUGHNESS = 0.8


@dataclass(frozen=True)
class ExtrusionMaterial:
    """What a renderer needs besides the map's texels.

    ``depth`` is in scene units (metres) along the surface normal; ``max_distance`` is the
    map's distance normalisation in texels; ``tiles`` is how often the map repeats over the
    unit UV square; ``max_steps`` bounds the march. ``floor``: a ray that meets no shape
    draws a floor at the extrusion depth instead of nothing (emboss; an inverted map engraves).
    """

    depth: float
    max_distance: float
    map_size: tuple[int, int]
    tiles: tuple[float, float] = (1.0, 1.0)
    tileable: bool = False
    max_steps: int = DEFAULT_MAX_STEPS
    distance_method: str = "exact"
    tex_coord: int = 0
    outward: float = 0.0  # texels: the wall is the level set at this distance from the shape
    map_region: tuple[int, int, int, int] | None = None  # x, y, width, height of the map in an atlas
    floor: bool = False

    def __post_init__(self) -> None:
        problem = _check(self)
        if problem:
            raise UsageError(problem)

    def to_extras(
        self,
        map_texture_index: int,
        chart_texture_index: int | None = None,
        *,
        map_digest: str | None = None,
        chart_digest: str | None = None,
        fallbacks: Mapping[str, str] | None = None,
    ) -> dict[str, Any]:
        """The JSON object stored under ``extras["extrutool"]``, in the oldest schema version
        that holds it; ``chart_texture_index`` is the material's chart map, if it has one. The
        digests (:func:`~extrutool.gltf.identity.texel_digest` of each texture's texels) are the
        maps' identity, which readers check the indices against; ``fallbacks`` names, by
        material field (:data:`FALLBACK_FIELDS`), the digest of each fallback texture given."""
        if self.floor or chart_texture_index is not None:
            version = FLOOR_SCHEMA_VERSION
        else:
            version = SCHEMA_VERSION if self.map_region is None else ATLAS_SCHEMA_VERSION
        extras: dict[str, Any] = {
            "version": version,
            "extrusionMap": _link(map_texture_index, map_digest, texCoord=self.tex_coord),
            "depth": float(self.depth),
            "maxDistance": float(self.max_distance),
            "mapSize": [int(self.map_size[0]), int(self.map_size[1])],
            "distanceMethod": self.distance_method,
            "tiles": [float(self.tiles[0]), float(self.tiles[1])],
            "tileable": bool(self.tileable),
            "maxSteps": int(self.max_steps),
            "outward": float(self.outward),
        }
        if fallbacks:
            extras["fallbacks"] = {field: fallbacks[field] for field in FALLBACK_FIELDS if field in fallbacks}
        if self.map_region is not None:
            extras["mapRegion"] = [int(v) for v in self.map_region]
        if version == FLOOR_SCHEMA_VERSION:
            extras["floor"] = bool(self.floor)
            if chart_texture_index is not None:
                extras["chartMap"] = _link(chart_texture_index, chart_digest)
        return extras


def _link(index: int, digest: str | None, **fields: Any) -> dict[str, Any]:
    link = {"index": int(index), **fields}
    return link if digest is None else {**link, "digest": digest}


class MaterialExtras(NamedTuple):
    """A material's extrutool extras, read: its parameters and the textures they name."""

    material: ExtrusionMaterial
    map_texture: int  # the extrusion map's glTF texture index
    chart_texture: int | None = None  # the chart map's (schema version 3), if the material has one
    #: The maps' identity (``sha256:...`` of their texels); None in assets written before it.
    map_digest: str | None = None
    chart_digest: str | None = None
    #: Material field (``baseColorTexture``, ``normalTexture``) -> digest of the fallback texture
    #: ``apply`` put there, so readers know it even where another tool dropped its mark.
    fallbacks: Mapping[str, str] = {}


def _check(material: ExtrusionMaterial) -> str | None:
    if not (_finite(material.depth) and material.depth > 0):
        return f"depth must be a positive number of scene units, got {material.depth}"
    if not (_finite(material.max_distance) and material.max_distance > 0):
        return f"maxDistance must be a positive number of texels, got {material.max_distance}"
    if len(material.tiles) != 2 or not all(_finite(t) and t > 0 for t in material.tiles):
        return f"tiles must be two positive numbers, got {material.tiles}"
    if not 1 <= material.max_steps <= MAX_STEPS_LIMIT:
        return f"maxSteps must be between 1 and {MAX_STEPS_LIMIT}, got {material.max_steps}"
    if len(material.map_size) != 2 or not all(isinstance(s, int) and s > 0 for s in material.map_size):
        return f"mapSize must be two positive integers, got {material.map_size}"
    if material.tex_coord < 0:
        return f"texCoord must be >= 0, got {material.tex_coord}"
    if not (_finite(material.outward) and 0.0 <= material.outward < material.max_distance):
        limit = f"{material.max_distance:g}"
        return f"outward must be at least 0 and below maxDistance ({limit} texels), got {material.outward}"
    region = material.map_region
    if region is not None and (
        len(region) != 4
        or not all(isinstance(v, int) and v >= 0 for v in region)
        or tuple(region[2:]) != tuple(material.map_size)
    ):
        return f"mapRegion must be [x, y, width, height] with the map's size, got {region}"
    if material.distance_method not in DISTANCE_METHODS:
        return f"distanceMethod must be one of {', '.join(DISTANCE_METHODS)}, got {material.distance_method!r}"
    if not isinstance(material.floor, bool):
        return f"floor must be true or false, got {material.floor!r}"
    return None


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def material_from_extras(
    extras: Any, origin: str | os.PathLike[str], material_name: str = "material"
) -> MaterialExtras | None:
    """Parse ``extras["extrutool"]``; None when the material has none."""
    if not isinstance(extras, dict) or EXTRAS_KEY not in extras:
        return None
    data = extras[EXTRAS_KEY]
    where = f"material {material_name!r}: extras.{EXTRAS_KEY}"

    def fail(problem: str) -> InputError:
        return InputError(f"{where}: {problem}", origin)

    if not isinstance(data, dict):
        raise fail("must be an object")
    version = data.get("version")
    newest = max(READABLE_VERSIONS)
    if version not in READABLE_VERSIONS or isinstance(version, bool):
        if isinstance(version, int) and not isinstance(version, bool) and version > newest:
            raise fail(f"schema version {version} is newer than this extrutool reads ({newest}); upgrade extrutool")
        readable = ", ".join(str(v) for v in READABLE_VERSIONS[:-1])
        raise fail(f"unsupported schema version {version!r} (this extrutool reads {readable} and {newest})")
    region = data.get("mapRegion")
    # Version 3 holds everything version 2 does: an atlas tile with a floor keeps its mapRegion.
    if version == ATLAS_SCHEMA_VERSION or (version == FLOOR_SCHEMA_VERSION and region is not None):
        if not (isinstance(region, list) and len(region) == 4 and all(_is_index(v) for v in region)):
            raise fail(f"mapRegion must be [x, y, width, height] in texels (schema version {version})")
    elif region is not None:
        raise fail("mapRegion needs schema version 2 or later")
    chart_texture = chart_digest = None
    if version == FLOOR_SCHEMA_VERSION:
        if "floor" not in data:
            raise fail("missing field floor (schema version 3)")
        if not isinstance(data["floor"], bool):
            raise fail("floor must be true or false")
        if "chartMap" in data:
            chart = data["chartMap"]
            if not isinstance(chart, dict) or not _is_index(chart.get("index")):
                raise fail("chartMap.index must be a texture index")
            chart_texture = int(chart["index"])
            chart_digest = _digest(chart, "chartMap", fail)
    else:
        for key in ("floor", "chartMap"):
            if key in data:
                raise fail(f"{key} needs schema version 3")
    required = (
        "extrusionMap",
        "depth",
        "maxDistance",
        "mapSize",
        "distanceMethod",
        "tiles",
        "tileable",
        "maxSteps",
        "outward",
    )
    missing = [key for key in required if key not in data]
    if missing:
        raise fail(f"missing field(s) {', '.join(missing)}")
    texture = data["extrusionMap"]
    if not isinstance(texture, dict) or not _is_index(texture.get("index")):
        raise fail("extrusionMap.index must be a texture index")
    map_digest = _digest(texture, "extrusionMap", fail)
    tex_coord = texture.get("texCoord", 0)
    if not _is_index(tex_coord):
        raise fail("extrusionMap.texCoord must be a non-negative integer")
    tiles, map_size = data["tiles"], data["mapSize"]
    if not (isinstance(tiles, list) and len(tiles) == 2 and all(_finite(t) for t in tiles)):
        raise fail("tiles must be [u, v]")
    if not (isinstance(map_size, list) and len(map_size) == 2 and all(_is_index(s) for s in map_size)):
        raise fail("mapSize must be [width, height]")
    if not isinstance(data["tileable"], bool):
        raise fail("tileable must be true or false")
    if not _is_index(data["maxSteps"]):
        raise fail("maxSteps must be an integer")
    for key in ("depth", "maxDistance", "outward"):
        if not _finite(data[key]):
            raise fail(f"{key} must be a number")
    try:
        material = ExtrusionMaterial(
            depth=float(data["depth"]),
            max_distance=float(data["maxDistance"]),
            map_size=(int(map_size[0]), int(map_size[1])),
            tiles=(float(tiles[0]), float(tiles[1])),
            tileable=data["tileable"],
            max_steps=int(data["maxSteps"]),
            distance_method=str(data["distanceMethod"]),
            tex_coord=int(tex_coord),
            outward=float(data["outward"]),
            map_region=None if region is None else tuple(int(v) for v in region),
            floor=bool(data.get("floor", False)),
        )
    except UsageError as error:
        raise fail(error.message) from None
    return MaterialExtras(
        material, int(texture["index"]), chart_texture, map_digest, chart_digest, _fallbacks(data, fail)
    )


def _fallbacks(data: dict, fail: Callable[[str], InputError]) -> dict[str, str]:
    """The ``fallbacks`` digests of the fields this extrutool knows; others a later one may add
    are passed over (a fallback it does not know is drawn as the material's own: still sound)."""
    given = data.get("fallbacks", {})
    if not isinstance(given, dict):
        raise fail("fallbacks must be an object")
    known = {field: digest for field, digest in given.items() if field in FALLBACK_FIELDS}
    if not all(is_digest(digest) for digest in known.values()):
        raise fail(f"fallbacks must map {' or '.join(FALLBACK_FIELDS)} to a '{DIGEST_ALGORITHM}:' digest")
    return known


def _digest(link: dict, field: str, fail: Callable[[str], InputError]) -> str | None:
    if "digest" not in link:
        return None  # written before links carried the map's identity: the index is trusted
    if not is_digest(link["digest"]):
        raise fail(f"{field}.digest must be '{DIGEST_ALGORITHM}:' and 64 lowercase hex digits")
    return link["digest"]


def _is_index(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0
