"""Repairing extrutool materials' map links in a document ``apply`` or ``unwrap`` rewrites.

The preview follows a stale link to the image with the map's digest and says so
(:mod:`extrutool.gltf.identity`); a command that writes the asset again repairs it instead, so
its output's links are sound, and refuses an asset whose map is gone rather than carry the
broken material on.
"""

from __future__ import annotations

import warnings
from collections.abc import Collection
from typing import TYPE_CHECKING

import pygltflib

from extrutool.gltf.constants import CLAMP_TO_EDGE, NEAREST, REPEAT
from extrutool.gltf.extras import EXTRAS_KEY, MAP_TEXTURE_NAMES, material_from_extras
from extrutool.gltf.identity import REWRITE_CAUSE, MapLinkWarning, find_linked_image, map_image_fits
from extrutool.gltf.materials import material_label
from extrutool.gltf.reader import texture_image

if TYPE_CHECKING:
    from extrutool.gltf.document import Document

#: How each linked map is sampled when its link needs a texture made again: extrusion maps repeat
#: (tiling), chart maps cover the UV square once (docs/format.md).
_WRAP = {"extrusionMap": REPEAT, "chartMap": CLAMP_TO_EDGE}


def repair_map_links(document: Document, skip: Collection[int] = ()) -> None:
    """Point every extrutool material's map links at their maps again where another tool has
    renumbered the textures (with a :class:`~extrutool.gltf.identity.MapLinkWarning`); an
    InputError when a map is gone. Materials in ``skip`` (by index: the ones ``apply`` is
    about to give a new map) are left alone, and so are links written before they carried a
    digest: nothing says which image they meant."""
    gltf = document.gltf
    for number, material in enumerate(gltf.materials):
        parsed = material_from_extras(material.extras, document.origin, material.name or f"#{number}")
        if parsed is None or number in skip:
            continue
        label = material_label(material, number)
        links = (
            ("extrusionMap", parsed.map_texture, parsed.map_digest),
            ("chartMap", parsed.chart_texture, parsed.chart_digest),
        )
        for field, texture, digest in links:
            if texture is None or digest is None:
                continue
            fits = (
                map_image_fits(parsed.material.map_size, parsed.material.map_region)
                if field == "extrusionMap"
                else None
            )
            found = find_linked_image(document.reader(), label, field, texture, digest, fits)
            if found.stale is None:
                continue
            repaired = _texture_of(document, found.image, field)
            material.extras[EXTRAS_KEY][field]["index"] = repaired
            warnings.warn(
                f"{document.origin}: {found.stale}: the output links it again, as texture {repaired} ({REWRITE_CAUSE})",
                MapLinkWarning,
                stacklevel=2,
            )


def _texture_of(document: Document, image: int, field: str) -> int:
    """A texture of ``image`` sampled as the map needs (nearest texels), made if none is."""
    gltf = document.gltf
    for index, texture in enumerate(gltf.textures):
        sampler = (
            gltf.samplers[texture.sampler]
            if texture.sampler is not None and texture.sampler < len(gltf.samplers)
            else None
        )
        if (
            texture_image(texture) == image
            and sampler is not None
            and sampler.magFilter == sampler.minFilter == NEAREST
        ):
            return index
    wrap = _WRAP[field]
    gltf.samplers.append(pygltflib.Sampler(magFilter=NEAREST, minFilter=NEAREST, wrapS=wrap, wrapT=wrap))
    gltf.textures.append(pygltflib.Texture(sampler=len(gltf.samplers) - 1, source=image, name=MAP_TEXTURE_NAMES[field]))
    return len(gltf.textures) - 1
