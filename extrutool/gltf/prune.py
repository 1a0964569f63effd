"""Pruning a :class:`~extrutool.gltf.document.Document`: accessors a step replaced, and the
bufferViews nothing refers to any more, dropped and the binary buffer compacted (``unwrap``);
textures a step replaced, with the images and samplers only they used (``apply`` again)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pygltflib

from extrutool.gltf.constants import VIEW_FREE_EXTENSIONS
from extrutool.gltf.document import Document, attribute_names
from extrutool.gltf.extras import EXTRAS_KEY


def _accessor_references(gltf: pygltflib.GLTF2) -> Iterator[tuple[Any, str]]:
    """(owner, key) pairs through which the document refers to accessors; owner[key] or getattr."""
    for mesh in gltf.meshes:
        for primitive in mesh.primitives:
            for name in attribute_names(primitive):
                yield primitive.attributes, name
            if primitive.indices is not None:
                yield primitive, "indices"
            for target in primitive.targets or []:
                for key in target:
                    yield target, key
    for skin in gltf.skins or []:
        if skin.inverseBindMatrices is not None:
            yield skin, "inverseBindMatrices"
    for animation in gltf.animations or []:
        for sampler in animation.samplers or []:
            yield sampler, "input"
            yield sampler, "output"


def _get(owner: Any, key: str) -> int:
    return owner[key] if isinstance(owner, dict) else getattr(owner, key)


def _put(owner: Any, key: str, value: int) -> None:
    if isinstance(owner, dict):
        owner[key] = value
    else:
        setattr(owner, key, value)


def prune(document: Document, candidates: set[int]) -> bool:
    """Drop the ``candidates`` accessors nothing refers to any more, then unreferenced
    bufferViews, and compact the binary buffer. Skipped (returns False) when the document uses
    an extension that might refer to accessors in ways this does not know."""
    gltf = document.gltf
    if set(gltf.extensionsUsed or []) - VIEW_FREE_EXTENSIONS:
        return False
    used = {_get(owner, key) for owner, key in _accessor_references(gltf)}
    kept = [index for index in range(len(gltf.accessors)) if index in used or index not in candidates]
    renumber = {old: new for new, old in enumerate(kept)}
    for owner, key in list(_accessor_references(gltf)):
        _put(owner, key, renumber[_get(owner, key)])
    gltf.accessors = [gltf.accessors[index] for index in kept]

    views_used = {a.bufferView for a in gltf.accessors if a.bufferView is not None}
    for accessor in gltf.accessors:
        if accessor.sparse is not None:
            views_used |= {accessor.sparse.indices.bufferView, accessor.sparse.values.bufferView}
    views_used |= {image.bufferView for image in gltf.images if image.bufferView is not None}
    kept_views = [index for index in range(len(gltf.bufferViews)) if index in views_used]
    view_number = {old: new for new, old in enumerate(kept_views)}
    for accessor in gltf.accessors:
        if accessor.bufferView is not None:
            accessor.bufferView = view_number[accessor.bufferView]
        if accessor.sparse is not None:
            accessor.sparse.indices.bufferView = view_number[accessor.sparse.indices.bufferView]
            accessor.sparse.values.bufferView = view_number[accessor.sparse.values.bufferView]
    for image in gltf.images:
        if image.bufferView is not None:
            image.bufferView = view_number[image.bufferView]
    blob = bytearray()
    views = []
    for index in kept_views:
        view = gltf.bufferViews[index]
        data = bytes(document.blob[view.byteOffset or 0 : (view.byteOffset or 0) + view.byteLength])
        blob.extend(b"\0" * (-len(blob) % 4))
        view.byteOffset = len(blob)
        blob.extend(data)
        views.append(view)
    gltf.bufferViews = views
    document.blob = blob
    document._reader = None
    return True


_CORE_TEXTURE_SLOTS = ("normalTexture", "occlusionTexture", "emissiveTexture")
_PBR_TEXTURE_SLOTS = ("baseColorTexture", "metallicRoughnessTexture")
_EXTRUTOOL_LINKS = ("extrusionMap", "chartMap")


def _texture_references(gltf: pygltflib.GLTF2) -> Iterator[tuple[Any, str]]:
    """(owner, key) pairs through which the document refers to textures: the materials' texture
    slots, the texture infos inside their extensions (every KHR_materials_* texture is an object
    with an "index"), and extrutool's map links in their extras."""
    for material in gltf.materials:
        for holder, slots in ((material, _CORE_TEXTURE_SLOTS), (material.pbrMetallicRoughness, _PBR_TEXTURE_SLOTS)):
            for slot in slots:
                info = getattr(holder, slot, None) if holder is not None else None
                if info is not None and isinstance(info.index, int):
                    yield info, "index"
        pending = [material.extensions] if isinstance(material.extensions, dict) else []
        while pending:
            value = pending.pop()
            if isinstance(value, dict):
                if isinstance(value.get("index"), int) and not isinstance(value["index"], bool):
                    yield value, "index"
                pending.extend(child for key, child in value.items() if key != "index")
            elif isinstance(value, list):
                pending.extend(value)
        ours = material.extras.get(EXTRAS_KEY) if isinstance(material.extras, dict) else None
        for link in _EXTRUTOOL_LINKS:
            entry = ours.get(link) if isinstance(ours, dict) else None
            if isinstance(entry, dict) and isinstance(entry.get("index"), int):
                yield entry, "index"


def _image_references(gltf: pygltflib.GLTF2) -> Iterator[tuple[Any, str]]:
    """(owner, key) pairs through which textures refer to images: ``source``, and the ``source``
    of each of their extensions (EXT_texture_webp, KHR_texture_basisu, ...)."""
    for texture in gltf.textures:
        yield from _texture_image_references(texture)


def _texture_image_references(texture: pygltflib.Texture) -> Iterator[tuple[Any, str]]:
    if isinstance(texture.source, int):
        yield texture, "source"
    for extension in (texture.extensions or {}).values() if isinstance(texture.extensions, dict) else ():
        if isinstance(extension, dict) and isinstance(extension.get("source"), int):
            yield extension, "source"


def _renumbered(items: list, drop: set[int], references: list[tuple[Any, str]]) -> list:
    """``items`` without the indices in ``drop``; ``references`` (to ``items``) renumbered."""
    kept = [index for index in range(len(items)) if index not in drop]
    number = {old: new for new, old in enumerate(kept)}
    for owner, key in {(id(owner), key): (owner, key) for owner, key in references}.values():  # each once
        _put(owner, key, number[_get(owner, key)])
    return [items[index] for index in kept]


def prune_textures(document: Document, candidates: set[int]) -> bool:
    """Drop the ``candidates`` textures nothing refers to any more, then the images and samplers
    that only dropped textures used, and the images' bufferViews (:func:`prune`). Skipped
    (returns False) when the document uses an extension that might refer to textures or images
    in ways this does not know, or holds a reference out of range (left for the readers)."""
    gltf = document.gltf
    top_level = set(gltf.extensions) if isinstance(gltf.extensions, dict) else set()
    if (set(gltf.extensionsUsed or []) | top_level) - VIEW_FREE_EXTENSIONS:
        return False
    texture_refs = list(_texture_references(gltf))
    if any(not 0 <= _get(owner, key) < len(gltf.textures) for owner, key in texture_refs):
        return False
    used = {_get(owner, key) for owner, key in texture_refs}
    dropped = {index for index in candidates if index not in used and 0 <= index < len(gltf.textures)}
    if not dropped:
        return True
    image_candidates = {
        _get(owner, key) for index in dropped for owner, key in _texture_image_references(gltf.textures[index])
    }
    sampler_candidates = {gltf.textures[index].sampler for index in dropped} - {None}
    gltf.textures = _renumbered(gltf.textures, dropped, texture_refs)

    image_refs = list(_image_references(gltf))
    if any(not 0 <= _get(owner, key) < len(gltf.images) for owner, key in image_refs):
        return True
    images_used = {_get(owner, key) for owner, key in image_refs}
    gltf.images = _renumbered(gltf.images, image_candidates - images_used, image_refs)

    samplers_used = {texture.sampler for texture in gltf.textures if texture.sampler is not None}
    sampler_refs = [(texture, "sampler") for texture in gltf.textures if texture.sampler is not None]
    if all(0 <= index < len(gltf.samplers) for index in samplers_used):
        gltf.samplers = _renumbered(gltf.samplers, sampler_candidates - samplers_used, sampler_refs)
    return prune(document, set())
