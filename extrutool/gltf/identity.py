"""Which image an extrusion material's maps are: a digest of their texels, and finding them again.

Only ``extras`` point at the extrusion and chart maps, and extras hold plain numbers: a tool that
knows nothing of extrutool renumbers or drops the textures and leaves the numbers as they were,
so the index may come to name the shape mask, a colour texture or nothing. The link therefore
carries the map's identity, a digest of its decoded texels and size. A reader checks it; where
the index no longer names the map it looks for an image with that digest (the tool kept the
image but renumbered it) and uses it with a :class:`MapLinkWarning`, and where no image has it
the map is gone and the reader stops with a message saying why and what to do.

The digest is of the decoded texels, not the file's bytes, so a lossless re-encoding (another
PNG compressor, palette or grey PNGs, lossless WebP, a dropped opaque alpha) keeps the identity, while any
change to a texel, resampling or lossy compression loses it.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from extrutool.core.errors import ExtrutoolWarning, InputError
from extrutool.core.images import check_image_size, image_dimensions, image_mime
from extrutool.gltf.reader import GltfReader, texture_image

DIGEST_ALGORITHM = "sha256"
_DIGEST = re.compile(rf"{DIGEST_ALGORITHM}:[0-9a-f]{{64}}")
#: What to tell a user whose maps a tool renumbered or dropped.
REWRITE_CAUSE = "the asset was probably rewritten by a tool that does not know extrutool's extras"
#: How to repair a stale link (the map is still in the asset).
REPAIR_FIX = "'extrutool gltf-transform copy IN OUT', or applying the map again, repairs the link"
#: What to do when the map is gone (nothing in the asset holds its texels any more).
REDO_FIX = (
    "run that tool again on the asset as it was before, as 'extrutool gltf-transform ...' (or with "
    "js/gltf-transform's --config), or apply the map again"
)


class MapLinkWarning(ExtrutoolWarning):
    """A material's map link named the wrong texture, and the map was found again by its digest
    (``extrutool validate`` reports it as an error: the asset should be repaired)."""


def rgba_texels(pixels: np.ndarray) -> np.ndarray:
    """Decoded texture pixels (H x W x 1 to 4) as H x W x 4: grey replicated to RGB, and an
    opaque alpha (the integer type's largest level, or 1.0 for float) where the image has none."""
    channels = pixels.shape[2]
    if channels == 4:
        return pixels
    top = np.iinfo(pixels.dtype).max if np.issubdtype(pixels.dtype, np.integer) else 1.0
    opaque = np.full((*pixels.shape[:2], 1), top, pixels.dtype)
    grey = pixels[..., :1]
    rgb = pixels[..., :3] if channels == 3 else np.repeat(grey, 3, axis=2)
    alpha = pixels[..., 1:2] if channels == 2 else opaque
    return np.ascontiguousarray(np.concatenate([rgb, alpha], axis=2))


def texel_digest(pixels: np.ndarray) -> str:
    """The identity of an image's texels: ``sha256:`` and the hex digest of its size, bit depth
    and RGBA levels (H x W x C; uint8 levels, uint16 levels, or float in [0, 1] for a 16-bit
    image as the reader decodes it)."""
    rgba = rgba_texels(pixels)
    if rgba.dtype == np.uint8:
        levels, bits = rgba, 8
    elif rgba.dtype == np.uint16:
        levels, bits = rgba.astype("<u2"), 16
    else:
        levels, bits = np.rint(np.clip(rgba, 0.0, 1.0) * 65535.0).astype("<u2"), 16
    height, width = rgba.shape[:2]
    digest = hashlib.new(DIGEST_ALGORITHM, f"extrutool texels {width}x{height} rgba{bits}\n".encode("ascii"))
    digest.update(np.ascontiguousarray(levels).tobytes())
    return f"{DIGEST_ALGORITHM}:{digest.hexdigest()}"


def is_digest(value: object) -> bool:
    return isinstance(value, str) and _DIGEST.fullmatch(value) is not None


class LinkedImage(NamedTuple):
    """The image a map link leads to: its index and pixels, and ``stale``, what was wrong with
    the link when its index did not name the image (None when it did)."""

    image: int
    pixels: np.ndarray
    stale: str | None = None


def find_linked_image(
    reader: GltfReader,
    label: str,
    field: str,
    index: int,
    digest: str,
    fits: Callable[[int, int], bool] | None = None,
) -> LinkedImage:
    """The image ``extras.extrutool.<field>`` of material ``label`` links to: texture
    ``index``'s when its texels have ``digest``, else the asset's image that has it; an
    :class:`InputError` saying why and what to do when none has. ``fits(width, height)`` says
    which image sizes could be the map's, so that only those are decoded in the search."""
    gltf = reader.gltf
    textures, image_count = gltf.textures or [], len(gltf.images or [])
    where = f"{label}: extras.extrutool.{field}.index {index}"
    named = texture_image(textures[index]) if 0 <= index < len(textures) else None
    if not 0 <= index < len(textures):
        found_there = f"names no texture (the asset has {len(textures)})"
    elif named is None or not 0 <= named < image_count:
        found_there = "names a texture without an image"
    elif (misfit := _misfit_or_problem(reader, named, fits, where)) is not None:
        # Not decoded: its header already says it cannot be the map, and decoding an image
        # within the limits can still take a gigabyte.
        found_there = misfit
    else:
        try:
            pixels = reader.image_pixels(named)
        except InputError as error:  # a format extrutool does not decode (KTX2, AVIF), or damage
            found_there = f"names an image extrutool cannot decode ({error.message})"
        else:
            if texel_digest(pixels) == digest:
                return LinkedImage(named, pixels)
            found_there = "names an image with other texels"
    for candidate in range(image_count):
        if candidate != named and _could_be_the_map(reader, candidate, fits):
            pixels = _pixels_or_none(reader, candidate)
            if pixels is not None and texel_digest(pixels) == digest:
                return LinkedImage(candidate, pixels, f"{where} {found_there}; image {candidate} has the map's digest")
    raise InputError(
        f"{where} {found_there}, and no image of the asset has the map's digest: the map is gone "
        f"({REWRITE_CAUSE}); {REDO_FIX}",
        reader.origin,
    )


def check_link_fits(
    reader: GltfReader, label: str, field: str, index: int, fits: Callable[[int, int], bool] | None
) -> None:
    """Refuses, from its header alone, a linked image that cannot hold the map: the check a link
    without a digest gets before its image is decoded (a bad index is left to the decoder's
    own message)."""
    textures = reader.gltf.textures or []
    named = texture_image(textures[index]) if 0 <= index < len(textures) else None
    if named is None or not 0 <= named < len(reader.gltf.images or []):
        return
    where = f"{label}: extras.extrutool.{field}.index {index}"
    if (size := _misfit_size(reader, named, fits, where)) is not None:
        raise InputError(f"{where} names a {size[0]}x{size[1]} image, which cannot hold {fits}", reader.origin)


class MapImageFits:
    """Which image sizes can hold an extrusion map of ``map_size`` texels: that size, or, for a
    tile of an atlas, any image covering its ``map_region``. Called with (width, height); its
    text says which, for messages."""

    def __init__(self, map_size: tuple[int, int], map_region: tuple[int, int, int, int] | None) -> None:
        self.map_size, self.map_region = tuple(map_size), map_region

    def __call__(self, width: int, height: int) -> bool:
        if self.map_region is None:
            return (width, height) == self.map_size
        x, y, w, h = self.map_region
        return width >= x + w and height >= y + h

    def __str__(self) -> str:
        if self.map_region is None:
            return f"the {self.map_size[0]}x{self.map_size[1]} map the extras' mapSize gives"
        return f"the extras' mapRegion {list(self.map_region)}"


def map_image_fits(
    map_size: tuple[int, int], map_region: tuple[int, int, int, int] | None
) -> Callable[[int, int], bool]:
    """Which image sizes can hold an extrusion map of ``map_size`` texels (:class:`MapImageFits`)."""
    return MapImageFits(map_size, map_region)


def _misfit_or_problem(
    reader: GltfReader, image: int, fits: Callable[[int, int], bool] | None, where: str
) -> str | None:
    """Why image ``image`` cannot be the map, from its header alone (its size, or a size over the
    limits), for a stale link's message; None when it may be."""
    try:
        size = _misfit_size(reader, image, fits, where)
    except InputError as error:
        return f"names an image extrutool will not decode ({error.message.removeprefix(where + ': ')})"
    return None if size is None else f"names a {size[0]}x{size[1]} image, which cannot hold {fits}"


def _misfit_size(
    reader: GltfReader, image: int, fits: Callable[[int, int], bool] | None, where: str
) -> tuple[int, int] | None:
    """The size image ``image``'s header gives, when ``fits`` says the map cannot have it; else
    None. A size over the image limits is refused as such, whether or not it fits."""
    size = image_dimensions(reader.image_bytes(image))
    if size is None:
        return None
    try:
        check_image_size(*size, 1, reader.origin)
    except InputError as error:
        raise InputError(f"{where}: image {image}: {error.message}", reader.origin) from None
    return size if fits is not None and not fits(*size) else None


def _could_be_the_map(reader: GltfReader, image: int, fits: Callable[[int, int], bool] | None) -> bool:
    """Whether image ``image`` may hold the map's texels, from its first bytes: a lossless
    format (PNG; WebP, which may be lossless) of a size ``fits`` allows."""
    try:
        data = reader.image_bytes(image)
    except InputError:  # an image whose file is missing holds no map either
        return False
    if image_mime(data) not in ("image/png", "image/webp"):
        return False
    size = image_dimensions(data)
    return fits is None or (size is not None and fits(*size))


def _pixels_or_none(reader: GltfReader, image: int) -> np.ndarray | None:
    try:
        return reader.image_pixels(image, keep=False)  # looked at once: a hostile asset's many images are not held
    except InputError:
        return None
