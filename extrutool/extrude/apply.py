"""Apply: an extrusion map and a mesh with UVs in, an asset ready to write as glTF out.

A mesh given as a file is kept whole (:mod:`extrutool.gltf.document`): its nodes, materials,
textures, extras and animations pass through, and only the targeted materials change. Meshes
built in memory (:class:`~extrutool.gltf.mesh.SurfaceMesh`) become a document of their own first.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import os
import pickle
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pygltflib

from extrutool.baking.atlas import MapAtlas, atlas_from_image, is_atlas_metadata
from extrutool.baking.extrusion_map import ExtrusionMap, map_from_rgba
from extrutool.core import limits, memo
from extrutool.core.errors import ExtrutoolWarning, InputError, UsageError
from extrutool.core.fileio import readable_file, write_bytes_atomic
from extrutool.core.march import DEFAULT_MAX_STEPS
from extrutool.gltf.attach import attach_extrusion, map_content_key, targeted_primitives
from extrutool.gltf.constants import ELEMENT_ARRAY_BUFFER
from extrutool.gltf.document import Document, empty_document, load_document, triangle_primitives
from extrutool.gltf.extras import CHART_MODES, DEFAULT_BASE_COLOR, DEFAULT_CHARTS, ExtrusionMaterial
from extrutool.gltf.links import repair_map_links
from extrutool.gltf.mesh import SurfaceMesh
from extrutool.gltf.nodes import scene_nodes
from extrutool.unwrap.options import UnwrapOptions
from extrutool.unwrap.unwrap import unwrap_document

if TYPE_CHECKING:
    from extrutool.core.images import Image


@dataclass(frozen=True)
class ExtrudedAsset:
    """What ``apply`` produces: a document and the extrusion its materials get, ready to write."""

    document: Document
    extrusion_map: ExtrusionMap | MapAtlas
    material: ExtrusionMaterial
    base_color: tuple[float, float, float, float] = DEFAULT_BASE_COLOR
    double_sided: bool = False
    name: str = "extrusion"
    materials: tuple[str, ...] | dict[str, str] | None = None  # names to extrude (atlas: name -> tile); None: all
    normal_map: bool = True  # the fallback normal map (with TANGENT) for viewers without extrutool
    charts: str = DEFAULT_CHARTS  # chart maps: "auto" (where the UVs are an atlas), "on" (required) or "off"
    # The last encoding (asset_to_glb), under a digest of everything it was made from. Encoding
    # costs most of a preview (the map's PNGs), and apply encodes once to check, so it is kept;
    # but ``document`` (and the map's arrays) can change in place, so a digest of the contents,
    # not the object, says whether it still holds. init=False: dataclasses.replace starts empty.
    _encoded: dict[bytes, bytes] = field(default_factory=dict, init=False, repr=False, compare=False)


def document_from_meshes(meshes: Sequence[SurfaceMesh]) -> Document:
    """A document with one node and one primitive (no material) per mesh."""
    document = empty_document()
    gltf = document.gltf
    for mesh in meshes:
        attributes = pygltflib.Attributes(
            POSITION=document.add_accessor(mesh.positions.astype(np.float32), bounds=True),
            NORMAL=document.add_accessor(mesh.normals.astype(np.float32)),
            TEXCOORD_0=document.add_accessor(mesh.uvs.astype(np.float32)),
        )
        indices = document.add_accessor(mesh.indices.reshape(-1).astype(np.uint32), target=ELEMENT_ARRAY_BUFFER)
        gltf.meshes.append(
            pygltflib.Mesh(name=mesh.name, primitives=[pygltflib.Primitive(attributes=attributes, indices=indices)])
        )
        gltf.nodes.append(pygltflib.Node(mesh=len(gltf.meshes) - 1, name=mesh.name))
        gltf.scenes[0].nodes.append(len(gltf.nodes) - 1)
    return document


def asset_to_glb(asset: ExtrudedAsset) -> bytes:
    """Serialise ``asset`` as one binary glTF 2.0 file (the asset itself is left unchanged).

    The bytes are those of the asset as it is now: an edit to its document since ``apply``, or a
    ``dataclasses.replace`` copy with other fields, is encoded afresh; an unchanged asset is not
    encoded twice (so its warnings, too, come once)."""
    try:
        map_key = map_content_key(asset.extrusion_map)
    except memo.UnkeyableContent:  # a subclass: pickled with the rest, and its images not memoised
        map_key = None
    key = _contents_digest(asset, map_key)
    if key is not None and key in asset._encoded:
        return asset._encoded[key]
    document = Document(
        copy.deepcopy(asset.document.gltf),
        bytearray(asset.document.blob),
        asset.document.origin,
        source=asset.document.source,  # the input's JSON, for the objects attaching leaves as they were
    )
    attach_extrusion(
        document,
        asset.extrusion_map,
        asset.material,
        materials=asset.materials,
        base_color=asset.base_color,
        double_sided=asset.double_sided,
        name=asset.name,
        with_normal_map=asset.normal_map,
        charts=asset.charts,
        map_key=map_key,
    )
    glb = document.to_glb()
    if key is not None:
        asset._encoded.clear()  # one encoding kept: an edited asset's earlier bytes are of no use
        asset._encoded[key] = glb
    return glb


def _contents_digest(asset: ExtrudedAsset, map_key: bytes | None) -> bytes | None:
    """A digest of every input of :func:`asset_to_glb` as it is now (None when some part, such
    as an object put into extras, cannot be pickled: then the asset is encoded every time).
    Pickling copies everything deepcopy would, so any change to the contents changes it; at
    worst an equal asset pickled differently misses. The map is in it as ``map_key``, its
    :func:`~extrutool.gltf.attach.map_content_key`, where it has one (its arrays digested in
    place, not pickled first). Costs about 5% of an encoding."""
    try:
        state = pickle.dumps(
            (
                asset.document.gltf,
                str(asset.document.origin),
                asset.extrusion_map if map_key is None else map_key,
                asset.material,
                asset.base_color,
                asset.double_sided,
                asset.name,
                asset.materials,
                asset.normal_map,
                asset.charts,
            ),
            protocol=pickle.HIGHEST_PROTOCOL,
        )
    except Exception:  # pickle raises many types (PicklingError, TypeError, AttributeError)
        return None
    digest = hashlib.blake2b(state, digest_size=32)
    digest.update(asset.document.blob)  # the largest part, hashed in place rather than pickled
    return digest.digest()


def save_asset(asset: ExtrudedAsset, path: str | os.PathLike[str]) -> Path:
    """Write ``asset`` to ``path`` (.glb) atomically."""
    return write_bytes_atomic(path, asset_to_glb(asset))


def load_any_map(path: str | os.PathLike[str]) -> ExtrusionMap | MapAtlas:
    """A map file, or an atlas of several (``bake`` with several shapes), read as what it is.

    Memoised by the file's bytes (:mod:`extrutool.core.memo`), with its suffix and the input
    limits in force: a file rewritten at the same path is read afresh, one read before is not
    decoded again. Each call returns a map of its own (the arrays copied)."""
    from extrutool.core.images import decode_file_data, read_image

    p = readable_file(path)
    # A file the memo could not hold is read as ever, without holding its bytes besides.
    if not memo.enabled() or p.stat().st_size > memo.memo_budget():
        return _map_from_image(read_image(path), path)
    data = p.read_bytes()
    key = memo.content_key("map file", data, p.suffix, dataclasses.astuple(limits.current()))
    held = memo.MEMO.get(key)
    if held is None:
        image = decode_file_data(data, p.suffix)  # the bytes the key is made of, not the file again
        if image is None:  # read_image's own error; or, the file rewritten since, its map, not held
            return _map_from_image(read_image(path), path)
        held = _frozen_map(_map_from_image(image, path))
        memo.MEMO.put(key, held, _map_bytes(held))
    return _copied_map(held)


def _map_from_image(image: Image, path: str | os.PathLike[str]) -> ExtrusionMap | MapAtlas:
    if is_atlas_metadata(image.metadata):
        return atlas_from_image(image.pixels, image.metadata, path, image.bits)
    return map_from_rgba(image.pixels, image.metadata, path, image.bits)


def _maps(emap: ExtrusionMap | MapAtlas) -> list[ExtrusionMap]:
    return list(emap.maps.values()) if isinstance(emap, MapAtlas) else [emap]


def _arrays(emap: ExtrusionMap) -> dict[str, np.ndarray]:
    """The map's array fields by name (stored_rgba too, when it has one)."""
    found = {field.name: getattr(emap, field.name) for field in dataclasses.fields(emap)}
    return {name: value for name, value in found.items() if isinstance(value, np.ndarray)}


def _map_bytes(emap: ExtrusionMap | MapAtlas) -> int:
    return sum(array.nbytes for each in _maps(emap) for array in _arrays(each).values())


def _frozen_map(emap: ExtrusionMap | MapAtlas) -> ExtrusionMap | MapAtlas:
    """``emap`` with its arrays made read-only, to be held in the memo."""
    for each in _maps(emap):
        for array in _arrays(each).values():
            memo.frozen_array(array)
    return emap


def _copied_map(emap: ExtrusionMap | MapAtlas) -> ExtrusionMap | MapAtlas:
    """A map of the caller's own: the held one's arrays copied (and writable), all else shared."""

    def copied(each: ExtrusionMap) -> ExtrusionMap:
        duplicate = copy.copy(each)
        for name, array in _arrays(each).items():
            object.__setattr__(duplicate, name, array.copy())  # frozen: the dataclass's own setter refuses
        return duplicate

    if isinstance(emap, MapAtlas):
        return dataclasses.replace(
            emap, maps={name: copied(each) for name, each in emap.maps.items()}, regions=dict(emap.regions)
        )
    return copied(emap)


def apply(
    mesh: SurfaceMesh | Sequence[SurfaceMesh] | str | os.PathLike[str],
    extrusion_map: ExtrusionMap | MapAtlas | str | os.PathLike[str],
    *,
    depth: float,
    tiles: tuple[float, float] = (1.0, 1.0),
    max_steps: int = DEFAULT_MAX_STEPS,
    outward: float = 0.0,
    base_color: tuple[float, float, float, float] = DEFAULT_BASE_COLOR,
    double_sided: bool = False,
    materials: Sequence[str] | Mapping[str, str] | None = None,
    uv_set: int = 0,
    unwrap: UnwrapOptions | bool | None = None,
    normal_map: bool = True,
    floor: bool = False,
    charts: str = DEFAULT_CHARTS,
    name: str = "extrusion",
) -> ExtrudedAsset:
    """Give ``mesh``'s materials the extrusion made from ``extrusion_map``.

    ``depth`` is in scene units (metres). ``tiles`` repeats the map (u, v) times over the unit
    UV square. ``outward`` (texels, paper section 4.3) moves the walls out to the level set at
    that distance from the shape, rounding its convex corners. ``double_sided`` (glTF's
    ``doubleSided``) draws back faces as well, each with its own extrusion going into the
    surface from that side (as a double-sided normal map flips for the back). ``materials``
    names the materials to extrude (default: all, and primitives without a material, which get
    one with ``base_color``); with an atlas (:class:`~extrutool.baking.atlas.MapAtlas`) it maps each
    material's name to its tile. ``uv_set`` is the TEXCOORD set the map uses. ``unwrap`` (True,
    or :class:`~extrutool.unwrap.options.UnwrapOptions`) first unwraps the targeted primitives
    (those ``materials`` chooses; the others keep their attributes) with xatlas
    (:func:`~extrutool.unwrap.unwrap.unwrap_document`) and uses the atlas.
    ``normal_map`` adds the fallback normal map for plain viewers (and TANGENT where missing).
    ``floor`` puts a floor at the extrusion depth, drawn where a ray meets no shape, so the shapes
    stand on it (emboss; a map baked with ``invert`` engraves); plain viewers then see the whole
    surface, opaque, with the shapes' rims in the normal map. ``charts`` says which materials get
    a chart map (:data:`~extrutool.gltf.extras.CHART_MODES`): ``"auto"`` those whose targeted
    primitives' UV triangles together are an atlas of non-overlapping charts (an unwrap's),
    ``"on"`` every one (an error naming the primitive where that is not so), ``"off"`` none.
    A ``depth`` above a quarter of the targeted surfaces' smallest extent gets an
    :class:`~extrutool.core.errors.ExtrutoolWarning` (see :func:`smallest_extent`).
    A path is read with :func:`~extrutool.gltf.document.load_document`, a map path with
    :func:`~extrutool.baking.extrusion_map.load_map`.
    """
    if len(base_color) != 4 or not all(0.0 <= float(c) <= 1.0 for c in base_color):
        raise UsageError(f"base colour must be 4 components (RGBA) in [0, 1], got {tuple(base_color)}")
    if not isinstance(uv_set, int) or not 0 <= uv_set <= 7:
        raise UsageError(f"UV set must be 0 to 7, got {uv_set!r}")
    if charts not in CHART_MODES:
        raise UsageError(f"charts must be one of {', '.join(CHART_MODES)}, got {charts!r}")
    document = _document(mesh, materials)
    emap = extrusion_map if isinstance(extrusion_map, (ExtrusionMap, MapAtlas)) else load_any_map(extrusion_map)
    first = next(iter(emap.maps.values())) if isinstance(emap, MapAtlas) else emap
    if unwrap is True:
        unwrap = UnwrapOptions()
    elif unwrap is False:
        unwrap = None
    elif unwrap is not None and not isinstance(unwrap, UnwrapOptions):
        raise UsageError(f"unwrap must be True, False or UnwrapOptions, got {type(unwrap).__name__}")
    if unwrap is not None:  # only the primitives the extrusion goes on: the others are not ours to change
        targeted = {(mesh_index, number) for mesh_index, number, _ in targeted_primitives(document, materials)}
        if not targeted:
            raise UsageError("no triangle primitive uses the chosen material(s)", document.origin)
        sets = {done.uv_set for done in unwrap_document(document, unwrap, only=targeted)}
        if len(sets) > 1:
            raise UsageError(
                f"the atlas lands in different UV sets ({', '.join(sorted(sets))}) because the primitives have "
                "different numbers of them: unwrap first with 'extrutool unwrap --replace-uvs'",
                document.origin,
            )
        uv_set = int(sets.pop().split("_")[1])
    material = ExtrusionMaterial(  # an atlas's tiles each get their own map's fields when attached
        depth=float(depth),
        max_distance=first.max_distance,
        map_size=first.size,
        tiles=(float(tiles[0]), float(tiles[1])),
        tileable=first.tileable,
        max_steps=int(max_steps),
        distance_method=first.distance_method,
        tex_coord=uv_set,
        outward=float(outward),
        floor=bool(floor),
    )
    extent = smallest_extent(document, materials)
    if extent is not None and material.depth > extent / 4.0:
        warnings.warn(
            f"{document.origin}: depth {material.depth:g} is more than a quarter of the smallest extent of the "
            f"targeted surfaces ({extent:.3g} m): the extrusion reaches deep into the object; depth is in scene "
            "units (metres), not texels or a fraction",
            ExtrutoolWarning,
            stacklevel=2,
        )
    asset = ExtrudedAsset(
        document=document,
        extrusion_map=emap,
        material=material,
        base_color=tuple(base_color),
        double_sided=bool(double_sided),
        name=name,
        materials=None
        if materials is None
        else dict(materials)
        if isinstance(materials, Mapping)
        else tuple(materials),
        normal_map=bool(normal_map),
        charts=charts,
    )
    asset_to_glb(asset)  # every check (names, UV sets) now, not when the asset is written
    return asset


#: Sides of a bounding box shorter than this share of its longest side count as flat (zero).
FLAT_SIDE = 1e-9


def smallest_extent(document: Document, materials: Sequence[str] | Mapping[str, str] | None = None) -> float | None:
    """The shortest side, in world space (node transforms applied), of the box round every
    triangle primitive that ``materials`` targets (None: all), leaving out sides that are flat
    (below :data:`FLAT_SIDE` of the longest): a lone quad's box has no thickness, and a quarter
    of nothing would call every depth implausible, so a quad's extent is its shorter edge. None
    when there is no extent at all (no targeted geometry, or a single point)."""
    reader = document.reader()
    chosen = {(mesh_index, number) for mesh_index, number, _ in targeted_primitives(document, materials)}
    if not chosen:
        return None

    read: dict[tuple[int, int], np.ndarray] = {}

    def positions(mesh_index: int, number: int) -> np.ndarray:
        if (mesh_index, number) not in read:  # a mesh several nodes draw is read once
            primitive = document.gltf.meshes[mesh_index].primitives[number]
            read[mesh_index, number] = reader.accessor(primitive.attributes.POSITION, ("VEC3",)).astype(np.float64)
        return read[mesh_index, number]

    lows, highs = [], []
    placed = False
    for _, node, matrix in scene_nodes(reader):
        for mesh_index, number in sorted(chosen):
            if node.mesh == mesh_index:
                world = positions(mesh_index, number) @ matrix[:3, :3].T + matrix[:3, 3]
                if len(world):
                    lows.append(world.min(axis=0))
                    highs.append(world.max(axis=0))
                placed = True
    if not placed:  # meshes no scene node draws: their own coordinates are all there is
        for mesh_index, number in sorted(chosen):
            local = positions(mesh_index, number)
            if len(local):
                lows.append(local.min(axis=0))
                highs.append(local.max(axis=0))
    if not lows:
        return None
    sides = np.max(highs, axis=0) - np.min(lows, axis=0)
    longest = float(sides.max())
    solid = sides[sides > FLAT_SIDE * longest]
    return float(solid.min()) if longest > 0 and len(solid) else None


def _document(
    mesh: SurfaceMesh | Sequence[SurfaceMesh] | str | os.PathLike[str],
    materials: Sequence[str] | Mapping[str, str] | None,
) -> Document:
    if isinstance(mesh, SurfaceMesh):
        return document_from_meshes([mesh])
    if isinstance(mesh, (str, os.PathLike)):
        document = load_document(mesh, repair_links=False)
        if not triangle_primitives(document):
            raise InputError("mesh has no triangles", document.origin)
        for _ in scene_nodes(document.reader()):  # the node tree and transforms, checked now
            pass
        # The materials getting the new map need no repair: their links are about to be replaced,
        # which is how an asset whose map another tool lost is mended.
        targeted = {primitive.material for _, _, primitive in targeted_primitives(document, materials)}
        repair_map_links(document, skip=targeted)
        return document
    return document_from_meshes(list(mesh))
