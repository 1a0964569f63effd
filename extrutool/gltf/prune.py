"""Pruning a :class:`~extrutool.gltf.document.Document`: accessors a step replaced, and the
bufferViews nothing refers to any more, dropped and the binary buffer compacted (``unwrap``)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pygltflib

from extrutool.gltf.constants import VIEW_FREE_EXTENSIONS
from extrutool.gltf.document import Document, attribute_names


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
