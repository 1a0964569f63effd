"""Attach the extrusion material to a document's materials, keeping everything else.

Each targeted material gets the extrusion parameters in ``extras["extrutool"]`` (its other
extras kept), the extrusion map as a texture, and the fallback for plain viewers: the shape as
its alpha mask (when it has no base colour texture of its own, and no floor: a floor covers the
whole surface, so the material stays opaque) and the baked normal map (when it has none), both
repeated like the extrusion through ``KHR_texture_transform``. Each fallback image (and its
sampler) is embedded only when some material uses it. Primitives drawn with a targeted material
get NORMAL and TANGENT when they lack them, since a normal map needs a tangent frame.

A material whose primitives' extrusion UV set is an atlas of charts that do not overlap (an
unwrap's) also gets a chart map (:mod:`extrutool.baking.charts`), baked from all its targeted
primitives' UV triangles together: the chart map belongs to the material, as the extrusion map
does, so primitives sharing a material share one UV layout's charts.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np
import pygltflib

from extrutool.baking.atlas import MapAtlas
from extrutool.baking.extrusion_map import ExtrusionMap
from extrutool.core import memo
from extrutool.core.errors import ExtrutoolWarning, InputError, UsageError
from extrutool.core.frames import vertex_tangents
from extrutool.core.images import png_bytes
from extrutool.gltf.constants import (
    CLAMP_TO_EDGE,
    LINEAR,
    LINEAR_MIPMAP_LINEAR,
    NEAREST,
    REPEAT,
    TEXTURE_TRANSFORM,
)
from extrutool.gltf.document import Document, primitive_indices, triangle_primitives
from extrutool.gltf.extras import (
    CHART_MODES,
    DEFAULT_BASE_COLOR,
    DEFAULT_CHARTS,
    DEFAULT_ROUGHNESS,
    EXTRAS_KEY,
    MAP_TEXTURE_NAMES,
    ExtrusionMaterial,
    material_from_extras,
)
from extrutool.gltf.fallback import (
    FALLBACK_MARK,
    FALLBACK_NAMES,
    FALLBACK_SLOT_FIELDS,
    is_fallback_texture,
    normal_map,
    shape_mask,
)
from extrutool.gltf.identity import texel_digest
from extrutool.gltf.mesh import vertex_normals
from extrutool.gltf.prune import prune_textures


@dataclass(frozen=True)
class Attached:
    """Which materials now carry the extrusion (by index), the extrusion map's texture, and
    each material's chart map texture (materials without one are absent)."""

    materials: tuple[int, ...]
    map_texture: int
    chart_textures: Mapping[int, int] = field(default_factory=dict)


def _texture(document: Document, image: int, sampler: int, name: str, extras: dict | None = None) -> int:
    document.gltf.textures.append(pygltflib.Texture(sampler=sampler, source=image, name=name, extras=extras or {}))
    return len(document.gltf.textures) - 1


def _texture_info(document: Document, cls, index: int, tex_coord: int, transform: dict | None):
    info = cls(index=index, texCoord=tex_coord)
    if transform:
        info.extensions = {TEXTURE_TRANSFORM: transform}
        document.use_extension(TEXTURE_TRANSFORM)
    return info


def targeted_primitives(
    document: Document, materials: Sequence[str] | Mapping[str, str] | None = None
) -> list[tuple[int, int, pygltflib.Primitive]]:
    """(mesh index, primitive index, primitive) of each triangle primitive that ``materials``
    (as :func:`attach_extrusion` takes them; None: every material, and primitives without one)
    would extrude."""
    names = list(materials) if isinstance(materials, Mapping) else materials
    targets, bare_primitives = _targets(document, names)
    return [
        (mesh_index, number, primitive)
        for mesh_index, number, primitive in triangle_primitives(document)
        if primitive.material in targets or (primitive.material is None and bare_primitives)
    ]


def _targets(document: Document, names: Sequence[str] | None) -> tuple[dict[int, str | None], bool]:
    """Material index -> the name it was chosen by (None: all chosen), and whether primitives
    without a material are included."""
    materials = document.gltf.materials
    if names is None:
        return {index: None for index in range(len(materials))}, True
    by_name: dict[str, list[int]] = {}
    for index, material in enumerate(materials):
        by_name.setdefault(material.name or "", []).append(index)
    chosen: dict[int, str | None] = {}
    for name in names:
        if name not in by_name:
            available = ", ".join(sorted(repr(n) for n in by_name if n)) or "none with names"
            raise UsageError(f"no material named {name!r} (the asset has {available})", document.origin)
        chosen.update({index: name for index in by_name[name]})
    return chosen, False


@dataclass(frozen=True)
class _Image:
    """One of the images attaching embeds, encoded: its PNG file's bytes and its texels' digest
    (immutable: held in the memo)."""

    png: bytes
    digest: str


def _encoded(pixels: np.ndarray, metadata: dict[str, str] | None = None) -> _Image:
    return _Image(png_bytes(pixels, metadata), texel_digest(pixels))


class _MapImages:
    """The three images every extruded material shares: the extrusion map's, its shape mask
    (``has_mask``: none with a floor, where the surface stays opaque) and its fallback normal map
    (``has_normals``). Each is made and encoded when first asked for (an asset whose materials
    have textures of their own needs no fallback), and memoised under the map's
    :func:`map_content_key` and its name: applying one map again and again encodes them once."""

    def __init__(
        self, extrusion_map: ExtrusionMap | MapAtlas, has_mask: bool, has_normals: bool, map_key: bytes | None
    ) -> None:
        self.map, self.has_mask, self.has_normals = extrusion_map, has_mask, has_normals
        self._map_key = map_key
        self._made: dict[str, _Image] = {}

    def extrusion(self) -> _Image:
        emap = self.map
        if isinstance(emap, ExtrusionMap):
            return self._image("extrusion", lambda: _encoded(emap.to_rgba(8), emap.metadata()))
        return self._image("extrusion", lambda: _encoded(emap.rgba(8), emap.metadata()))

    def mask(self) -> _Image:
        return self._image("mask", lambda: _encoded(self._per_tile(shape_mask)))

    def normals(self) -> _Image:
        return self._image("normals", lambda: _encoded(self._per_tile(normal_map)))

    def _per_tile(self, make: Callable[[ExtrusionMap], np.ndarray]) -> np.ndarray:
        if isinstance(self.map, ExtrusionMap):
            return make(self.map)
        return self.map.pack({name: make(emap) for name, emap in self.map.maps.items()})

    def _image(self, which: str, encode: Callable[[], _Image]) -> _Image:
        if which not in self._made:
            self._made[which] = self._memoised(which, encode)
        return self._made[which]

    def _memoised(self, which: str, encode: Callable[[], _Image]) -> _Image:
        if not memo.enabled():
            return encode()
        if self._map_key is None:
            try:
                self._map_key = map_content_key(self.map)
            except memo.UnkeyableContent:
                return encode()
        return memo.remembered(
            "attached image", (self._map_key, which), encode, size=lambda image: len(image.png) + len(image.digest)
        )


_ATLAS_FIELDS = {"maps", "regions", "size", "padding"}


def map_content_key(extrusion_map: ExtrusionMap | MapAtlas) -> bytes:
    """A digest of everything an extrusion map (or atlas) is: every field, arrays by content.
    What attaching makes of a map depends on nothing else, so it is memoised under this key;
    :class:`~extrutool.core.memo.UnkeyableContent` for a subclass, whose other attributes it
    could not know."""
    kind = type(extrusion_map)
    if kind is MapAtlas:
        if {each.name for each in dataclasses.fields(MapAtlas)} != _ATLAS_FIELDS:
            raise memo.UnkeyableContent("MapAtlas has fields this digest does not know")
        tiles = tuple((name, map_content_key(each)) for name, each in extrusion_map.maps.items())
        regions = tuple((name, tuple(region)) for name, region in extrusion_map.regions.items())
        return memo.content_key("atlas", tiles, regions, tuple(extrusion_map.size), extrusion_map.padding)
    if kind is not ExtrusionMap:
        raise memo.UnkeyableContent(f"cannot digest a {kind.__qualname__}")
    fields = tuple((each.name, getattr(extrusion_map, each.name)) for each in dataclasses.fields(extrusion_map))
    return memo.content_key("extrusion map", *(part for pair in fields for part in pair))


def _plan(
    extrusion_map: ExtrusionMap | MapAtlas,
    material: ExtrusionMaterial,
    materials: Sequence[str] | Mapping[str, str] | None,
    origin,
) -> tuple[Sequence[str] | None, dict[str | None, tuple[ExtrusionMaterial, dict | None]]]:
    """The material names to target, and per name (None: every target) the extrusion
    parameters and the KHR_texture_transform of its fallback textures."""
    tiles = (float(material.tiles[0]), float(material.tiles[1]))
    if isinstance(extrusion_map, ExtrusionMap):
        if isinstance(materials, Mapping):
            raise UsageError("material=tile assignments need an atlas map (bake several shapes into one)", origin)
        transform = {"scale": list(tiles)} if tiles != (1.0, 1.0) else None
        return materials, {None: (material, transform)}
    atlas = extrusion_map
    if not isinstance(materials, Mapping) or not materials:
        raise UsageError(
            f"an atlas holds {len(atlas.maps)} maps ({', '.join(atlas.maps)}): give each material its tile "
            "(apply --material NAME=TILE)",
            origin,
        )
    if tiles != (1.0, 1.0):
        raise UsageError(
            "an atlas tile cannot repeat (--tiles): plain viewers' texture transforms repeat the "
            "whole atlas; bake the map on its own to tile it",
            origin,
        )
    plan = {}
    for material_name, tile in materials.items():
        if tile not in atlas.maps:
            raise UsageError(f"the atlas has no tile {tile!r} (it has {', '.join(atlas.maps)})", origin)
        emap = atlas.maps[tile]
        offset, scale = atlas.transform(tile)
        per_tile = replace(
            material,
            max_distance=emap.max_distance,
            map_size=emap.size,
            tileable=emap.tileable,
            distance_method=emap.distance_method,
            map_region=atlas.regions[tile],
        )
        plan[material_name] = (per_tile, {"offset": offset, "scale": scale})
    return list(materials), plan


def attach_extrusion(
    document: Document,
    extrusion_map: ExtrusionMap | MapAtlas,
    material: ExtrusionMaterial,
    *,
    materials: Sequence[str] | Mapping[str, str] | None = None,
    base_color: tuple[float, float, float, float] = DEFAULT_BASE_COLOR,
    double_sided: bool = False,
    name: str = "extrusion",
    with_normal_map: bool = True,
    charts: str = DEFAULT_CHARTS,
    chart_size: int | None = None,
    map_key: bytes | None = None,
) -> Attached:
    """Give the named ``materials`` (default: every material, and primitives without one) the
    extrusion; modifies ``document`` in place. With an atlas, ``materials`` maps each material
    name to its tile, and every material addresses its tile of the one shared texture.
    ``with_normal_map``: add the fallback normal map (and the TANGENT it needs); without it
    plain viewers see the shape mask alone (with a floor: the plain surface).
    ``charts`` (one of :data:`~extrutool.gltf.extras.CHART_MODES`) says which materials get a chart map of
    ``chart_size`` texels a side (default :data:`~extrutool.baking.charts.CHART_MAP_SIZE`).
    ``map_key``: the map's :func:`map_content_key` where the caller has just made it (``apply``
    does), so that the map is not digested twice; the images made of it are memoised under it."""
    if charts not in CHART_MODES:
        raise UsageError(f"charts must be one of {', '.join(CHART_MODES)}, got {charts!r}")
    gltf = document.gltf
    names, plan = _plan(extrusion_map, material, materials, document.origin)
    images = _MapImages(extrusion_map, not material.floor, with_normal_map, map_key)
    targets, bare_primitives = _targets(document, names)
    primitives = triangle_primitives(document)
    drawn = [p for _, _, p in primitives if (p.material in targets) or (p.material is None and bare_primitives)]
    drawn_ids = {id(p) for p in drawn}
    if not drawn:
        raise UsageError("no triangle primitive uses the chosen material(s)", document.origin)
    tex_coord = material.tex_coord
    for mesh_index, number, primitive in primitives:
        if id(primitive) in drawn_ids and getattr(primitive.attributes, f"TEXCOORD_{tex_coord}", None) is None:
            raise InputError(
                f"primitive {gltf.meshes[mesh_index].name or mesh_index}/{number} has no TEXCOORD_{tex_coord}; "
                "unwrap it first ('extrutool unwrap', or 'apply --unwrap')",
                document.origin,
            )

    # Applying again: the previous map, its chart map and its fallbacks make way for this one's,
    # and go, with their images and samplers, unless something else still uses them.
    replaced: set[int] = set()
    for index in targets:
        replaced |= _drop_fallbacks(document, index)
        replaced |= _drop_map_links(document, index)
    if replaced:
        prune_textures(document, replaced)
    adds_material = bare_primitives and any(p.material is None for p in drawn)
    # A fallback image goes in only where some target lacks a texture of its own in that slot: an
    # image no material draws is bytes in every copy of the asset (and the validator's UNUSED_OBJECT).
    chosen = [gltf.materials[index] for index in targets]
    use_mask = images.has_mask and (adds_material or any(_base_color_texture(m) is None for m in chosen))
    use_normals = images.has_normals and (adds_material or any(m.normalTexture is None for m in chosen))
    smooth: int | None = None
    if use_mask or use_normals:
        gltf.samplers.append(
            pygltflib.Sampler(magFilter=LINEAR, minFilter=LINEAR_MIPMAP_LINEAR, wrapS=REPEAT, wrapT=REPEAT)
        )
        smooth = len(gltf.samplers) - 1
    gltf.samplers.append(pygltflib.Sampler(magFilter=NEAREST, minFilter=NEAREST, wrapS=REPEAT, wrapT=REPEAT))
    exact = len(gltf.samplers) - 1
    map_texture = _texture(
        document,
        document.add_png_data(images.extrusion().png, MAP_TEXTURE_NAMES["extrusionMap"]),
        exact,
        MAP_TEXTURE_NAMES["extrusionMap"],
    )
    map_digest = images.extrusion().digest  # the link's identity: readers check it (identity.py)
    mask_texture = None
    if use_mask:
        mask_name = FALLBACK_NAMES["mask"]
        mask_texture = _texture(
            document,
            document.add_png_data(images.mask().png, mask_name),
            smooth,
            mask_name,
            copy.deepcopy(FALLBACK_MARK),
        )
    normal_texture = None
    if use_normals:
        normals_name = FALLBACK_NAMES["normals"]
        normal_texture = _texture(
            document,
            document.add_png_data(images.normals().png, normals_name),
            smooth,
            normals_name,
            copy.deepcopy(FALLBACK_MARK),
        )

    if adds_material:
        gltf.materials.append(
            pygltflib.Material(
                name=name,
                pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
                    baseColorFactor=list(base_color), metallicFactor=0.0, roughnessFactor=DEFAULT_ROUGHNESS
                ),
            )
        )
        new_index = len(gltf.materials) - 1
        targets[new_index] = None
        for primitive in drawn:
            if primitive.material is None:
                primitive.material = new_index
    chart_textures: dict[int, int] = {}
    chart_digests: dict[int, str] = {}
    if charts != "off":
        drawn_by_material: dict[int, list[tuple[str, pygltflib.Primitive]]] = {}
        for mesh_index, number, primitive in primitives:
            if id(primitive) in drawn_ids:
                label = f"{gltf.meshes[mesh_index].name or mesh_index}/{number}"
                drawn_by_material.setdefault(primitive.material, []).append((label, primitive))
        chart_maps = _chart_maps(document, drawn_by_material, tex_coord, charts == "on", chart_size)
        if chart_maps:
            # Chart numbers are labels, never blended; and a chart map covers the UV square once,
            # so a read just outside it must see the edge, not the far side.
            gltf.samplers.append(
                pygltflib.Sampler(magFilter=NEAREST, minFilter=NEAREST, wrapS=CLAMP_TO_EDGE, wrapT=CLAMP_TO_EDGE)
            )
            clamped = len(gltf.samplers) - 1
            for index, chart in sorted(chart_maps.items()):
                chart_textures[index] = _texture(
                    document,
                    document.add_png(chart, MAP_TEXTURE_NAMES["chartMap"]),
                    clamped,
                    MAP_TEXTURE_NAMES["chartMap"],
                )
                chart_digests[index] = texel_digest(chart)
    with_our_normals: set[int] = set()
    for index, chosen_by in sorted(targets.items()):
        extrusion, transform = plan[chosen_by] if chosen_by in plan else plan[None]
        target = gltf.materials[index]
        label = target.name or f"#{index}"
        if target.extras is None or target.extras == {}:
            target.extras = {}
        if not isinstance(target.extras, dict):
            raise InputError(
                f"material {label}: its extras are not a JSON object; cannot add extrutool's", document.origin
            )
        fallbacks: dict[str, str] = {}
        pbr = target.pbrMetallicRoughness or pygltflib.PbrMetallicRoughness()
        target.pbrMetallicRoughness = pbr
        if not images.has_mask:
            pass  # a floor: every pixel of the surface is drawn, so plain viewers get no mask either
        elif pbr.baseColorTexture is None:
            pbr.baseColorTexture = _texture_info(document, pygltflib.TextureInfo, mask_texture, tex_coord, transform)
            target.alphaMode, target.alphaCutoff = "MASK", 0.5
            fallbacks["baseColorTexture"] = images.mask().digest
        else:
            warnings.warn(
                f"{document.origin}: material {label} keeps its base colour texture: plain viewers show no shape mask",
                ExtrutoolWarning,
                stacklevel=2,
            )
        if not images.has_normals:
            pass
        elif target.normalTexture is None:
            target.normalTexture = _texture_info(
                document, pygltflib.NormalMaterialTexture, normal_texture, tex_coord, transform
            )
            with_our_normals.add(index)
            fallbacks["normalTexture"] = images.normals().digest
        else:
            warnings.warn(
                f"{document.origin}: material {label} keeps its own normal map instead of the shapes' relief",
                ExtrutoolWarning,
                stacklevel=2,
            )
        if double_sided:
            target.doubleSided = True
        # The fallbacks' digests too: a tool that drops the textures' marks keeps their texels.
        target.extras = {
            **target.extras,
            EXTRAS_KEY: extrusion.to_extras(
                map_texture_index=map_texture,
                chart_texture_index=chart_textures.get(index),
                map_digest=map_digest,
                chart_digest=chart_digests.get(index),
                fallbacks=fallbacks,
            ),
        }
    for mesh_index, number, primitive in primitives:
        if primitive.material in with_our_normals:
            _add_frame(document, primitive, f"{gltf.meshes[mesh_index].name or mesh_index}/{number}", tex_coord)
    return Attached(tuple(sorted(targets)), map_texture, chart_textures)


def _drop_map_links(document: Document, index: int) -> set[int]:
    """Remove material ``index``'s extrutool extras (attaching writes new ones); the textures
    its map links named."""
    material = document.gltf.materials[index]
    parsed = material_from_extras(material.extras, document.origin, material.name or f"#{index}")
    if parsed is None:
        return set()
    material.extras = {key: value for key, value in material.extras.items() if key != EXTRAS_KEY}
    return {parsed.map_texture} | ({parsed.chart_texture} if parsed.chart_texture is not None else set())


def _drop_fallbacks(document: Document, index: int) -> set[int]:
    """Remove from material ``index`` the fallback textures an earlier ``apply`` gave it (with the
    MASK alpha mode the shape mask brought): they show the earlier map's shapes. Returns the
    textures removed."""
    removed: set[int] = set()
    material = document.gltf.materials[index]
    parsed = material_from_extras(material.extras, document.origin, material.name or f"#{index}")
    digests = {} if parsed is None else parsed.fallbacks
    textures = document.gltf.textures
    for slot, info in (("base_color", _base_color_texture(material)), ("normal", material.normalTexture)):
        if info is None or not isinstance(info.index, int) or not 0 <= info.index < len(textures):
            continue
        texture = textures[info.index]
        expected = digests.get(FALLBACK_SLOT_FIELDS[slot])
        if not is_fallback_texture(
            slot, texture.name, texture.extras, expected_digest=expected, digest=partial(_digest, document, info.index)
        ):
            continue
        removed.add(info.index)
        if slot == "normal":
            material.normalTexture = None
        else:
            material.pbrMetallicRoughness.baseColorTexture = None
            if material.alphaMode == "MASK":
                material.alphaMode, material.alphaCutoff = "OPAQUE", None
    return removed


def _digest(document: Document, texture: int) -> str | None:
    try:
        return texel_digest(document.reader().texture_pixels(texture))
    except InputError:
        return None  # not a fallback extrutool wrote: those decode


def _base_color_texture(material: pygltflib.Material) -> pygltflib.TextureInfo | None:
    pbr = material.pbrMetallicRoughness
    return None if pbr is None else pbr.baseColorTexture


def _chart_maps(
    document: Document,
    drawn_by_material: Mapping[int, Sequence[tuple[str, pygltflib.Primitive]]],
    tex_coord: int,
    required: bool,
    size: int | None,
) -> dict[int, np.ndarray]:
    """Each material's chart map from all its primitives' UV triangles together (materials
    whose UVs are not an atlas of non-overlapping charts get none, or with ``required`` an
    error naming the primitive)."""
    from extrutool.baking.charts import CHART_MAP_SIZE, chart_map_with_reason  # only when charts are baked

    side = CHART_MAP_SIZE if size is None else size
    found: dict[int, np.ndarray] = {}
    for index, drawn in drawn_by_material.items():
        layouts = [_uv_triangles(document, primitive, label, tex_coord) for label, primitive in drawn]
        chart, reason = chart_map_with_reason(*_concatenated(layouts), side)
        if chart is not None:
            found[index] = chart
            continue
        # Name what is wrong: a primitive whose own UVs are no atlas, else that they overlap together.
        if len(drawn) == 1:
            alone = [(drawn[0][0], reason)]
        else:
            alone = [
                (label, why)
                for (label, _), layout in zip(drawn, layouts, strict=True)
                if (why := chart_map_with_reason(*layout, side)[1])
            ]
        material = document.gltf.materials[index].name or f"#{index}"
        if alone:
            problem = "; ".join(
                f"primitive {label} (material {material}): TEXCOORD_{tex_coord} is not an atlas of "
                f"non-overlapping charts ({why})"
                for label, why in alone
            )
        else:
            problem = (
                f"material {material}: the UV charts of its primitives {', '.join(label for label, _ in drawn)} "
                f"overlap one another in TEXCOORD_{tex_coord} ({reason})"
            )
        if required:
            raise UsageError(
                f"{problem}, so it can have no chart map; unwrap it (apply --unwrap) or use --charts auto",
                document.origin,
            )
        if not alone:  # each primitive is unwrapped, so a chart map was surely meant
            warnings.warn(f"{document.origin}: {problem}: it gets no chart map", ExtrutoolWarning, stacklevel=3)
    return found


def _uv_triangles(
    document: Document, primitive: pygltflib.Primitive, label: str, tex_coord: int
) -> tuple[np.ndarray, np.ndarray]:
    uvs = document.reader().accessor(getattr(primitive.attributes, f"TEXCOORD_{tex_coord}"), ("VEC2",))
    triangles = primitive_indices(document, primitive, label)
    if len(triangles) and triangles.max() >= len(uvs):
        raise InputError(f"primitive {label} has fewer TEXCOORD_{tex_coord} than positions", document.origin)
    return uvs.astype(np.float64), triangles


def _concatenated(layouts: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    if len(layouts) == 1:
        return layouts[0]
    offsets = np.cumsum([0] + [len(uvs) for uvs, _ in layouts[:-1]])
    uvs = np.concatenate([uvs for uvs, _ in layouts])
    triangles = np.concatenate([triangles + offset for (_, triangles), offset in zip(layouts, offsets, strict=True)])
    return uvs, triangles


def _add_frame(document: Document, primitive: pygltflib.Primitive, name: str, tex_coord: int) -> None:
    """NORMAL where missing, and TANGENT for the normal map's UV set: where missing, or made
    again when the map reads another set than TEXCOORD_0 (which existing tangents follow)."""
    attributes = primitive.attributes
    if attributes.NORMAL is not None and attributes.TANGENT is not None and tex_coord == 0:
        return
    positions = document.read(attributes.POSITION, ("VEC3",)).astype(np.float64)
    indices = primitive_indices(document, primitive, name)
    if attributes.NORMAL is None:
        normals = vertex_normals(positions.astype(np.float32), indices)
        attributes.NORMAL = document.add_accessor(normals.astype(np.float32))
    else:
        normals = document.reader().accessor(attributes.NORMAL, ("VEC3",)).astype(np.float64)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    uvs = document.reader().accessor(getattr(attributes, f"TEXCOORD_{tex_coord}"), ("VEC2",)).astype(np.float64)
    if len(normals) != len(positions) or len(uvs) != len(positions):
        raise InputError(f"primitive {name} has attributes of different lengths", document.origin)
    attributes.TANGENT = document.add_accessor(vertex_tangents(positions, normals, uvs, indices))
