"""glTF 2.0 materials as the preview shades them: the metallic-roughness model's factors, its
texture slots (each with its UV set, ``KHR_texture_transform`` and sampler), alpha, and the
``KHR_materials_unlit`` and ``KHR_materials_emissive_strength`` extensions.

GL-free values: :mod:`extrutool.gltf.scene` reads them and the renderer turns the slots in use
into feature flags (a material without textures compiles no texture reads).
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import pygltflib

from extrutool.core.errors import ExtrutoolWarning, InputError
from extrutool.gltf.constants import (
    ALPHA_MODES,
    MAG_FILTERS,
    MATERIALS_EMISSIVE_STRENGTH,
    MATERIALS_UNLIT,
    MAX_UV_SETS,
    MIN_FILTERS,
    REPEAT,
    TEXTURE_SLOTS,
    TEXTURE_TRANSFORM,
    WRAP_MODES,
)
from extrutool.gltf.reader import finite_numbers, texture_image

IDENTITY_UV_TRANSFORM = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)

Color3 = tuple[float, float, float]
Color4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class TextureRef:
    """One texture slot's reference: which texture, which UV set, how UVs are transformed and
    how the texture is sampled.

    - ``texture``: the glTF texture index; its decoded pixels are ``Scene.textures[texture]``.
    - ``tex_coord``: the UV set, after ``KHR_texture_transform``'s own ``texCoord`` override.
    - ``transform``: ``KHR_texture_transform`` as a 2 x 3 matrix, row-major:
      ``uv' = (t[0] u + t[1] v + t[2], t[3] u + t[4] v + t[5])``, i.e. T(offset) R(rotation) S(scale).
    - ``wrap``: GL wrap codes for S and T (REPEAT, CLAMP_TO_EDGE, MIRRORED_REPEAT).
    - ``filters``: GL magnification and minification filter codes; None where the sampler
      leaves one out (then LINEAR and LINEAR_MIPMAP_LINEAR).
    """

    texture: int
    tex_coord: int = 0
    transform: tuple[float, float, float, float, float, float] = IDENTITY_UV_TRANSFORM
    wrap: tuple[int, int] = (REPEAT, REPEAT)
    filters: tuple[int | None, int | None] = (None, None)


@dataclass(frozen=True)
class SurfaceMaterial:
    """A glTF material's shading inputs, with the specification's defaults.

    A primitive without a material gets ``SurfaceMaterial()``: the specification's default
    material (white, fully metallic, fully rough)."""

    name: str = ""
    base_color: Color4 = (1.0, 1.0, 1.0, 1.0)  # linear RGBA factor
    metallic: float = 1.0
    roughness: float = 1.0
    emissive: Color3 = (0.0, 0.0, 0.0)  # linear factor
    emissive_strength: float = 1.0  # KHR_materials_emissive_strength
    normal_scale: float = 1.0
    occlusion_strength: float = 1.0
    alpha_mode: str = "OPAQUE"  # one of ALPHA_MODES
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    unlit: bool = False  # KHR_materials_unlit: the base colour as it is, no lighting
    base_color_texture: TextureRef | None = None  # sRGB RGBA
    metallic_roughness_texture: TextureRef | None = None  # linear: G roughness, B metalness
    normal_texture: TextureRef | None = None  # linear tangent-space normals
    occlusion_texture: TextureRef | None = None  # linear: R occlusion
    emissive_texture: TextureRef | None = None  # sRGB RGB

    def __post_init__(self) -> None:
        if self.alpha_mode not in ALPHA_MODES:
            raise ValueError(f"alpha mode must be one of {', '.join(ALPHA_MODES)}, got {self.alpha_mode!r}")

    def textures(self) -> dict[str, TextureRef]:
        """The slots in use, by slot name (one of :data:`TEXTURE_SLOTS`)."""
        return {slot: ref for slot in TEXTURE_SLOTS if (ref := getattr(self, f"{slot}_texture")) is not None}

    def uv_sets_used(self) -> int:
        """How many UV sets the textures need passed (1 + the highest ``tex_coord``; 0: none)."""
        return max((ref.tex_coord + 1 for ref in self.textures().values()), default=0)


SURFACE_MATERIAL_FIELDS = tuple(field.name for field in fields(SurfaceMaterial))

#: Each slot's name in glTF's JSON, as messages name it.
SLOT_FIELDS = {
    "base_color": "pbrMetallicRoughness.baseColorTexture",
    "metallic_roughness": "pbrMetallicRoughness.metallicRoughnessTexture",
    "normal": "normalTexture",
    "occlusion": "occlusionTexture",
    "emissive": "emissiveTexture",
}


def material_label(material: pygltflib.Material, index: int) -> str:
    """How messages name a material: its index, and its name when it has one."""
    return f"material {index} {material.name!r}" if material.name else f"material {index}"


def read_material(
    material: pygltflib.Material,
    index: int,
    origin: str | os.PathLike[str],
    textures: Sequence[pygltflib.Texture],
    samplers: Sequence[pygltflib.Sampler],
) -> SurfaceMaterial:
    """glTF material ``index`` as a checked :class:`SurfaceMaterial`; ``textures`` and
    ``samplers`` are the document's, to resolve each slot's texture, wrap modes and filters.

    Values outside the specification's ranges are one :class:`InputError` naming the material
    and the field. A slot whose texture has no ``source`` (only an image extrutool cannot
    decode, such as ``KHR_texture_basisu``) is dropped with one
    :class:`ExtrutoolWarning`: the rest of the material still draws. The extrutool extras are
    read by :func:`extrutool.gltf.extras.material_from_extras`, not here."""
    where = material_label(material, index)

    def fail(problem: str) -> InputError:
        return InputError(f"{where}: {problem}", origin)

    pbr = material.pbrMetallicRoughness or pygltflib.PbrMetallicRoughness()
    base_color = _unit_numbers(pbr.baseColorFactor, (1.0, 1.0, 1.0, 1.0))
    if base_color is None:
        raise fail("baseColorFactor must be 4 numbers in [0, 1]")
    emissive = _unit_numbers(material.emissiveFactor, (0.0, 0.0, 0.0))
    if emissive is None:
        raise fail("emissiveFactor must be 3 numbers in [0, 1]")
    extensions = _object(material.extensions, "extensions", fail)
    strength = _object(extensions.get(MATERIALS_EMISSIVE_STRENGTH), f"extensions.{MATERIALS_EMISSIVE_STRENGTH}", fail)
    alpha_mode = "OPAQUE" if material.alphaMode is None else material.alphaMode
    if alpha_mode not in ALPHA_MODES:
        raise fail(f"alphaMode must be one of {', '.join(ALPHA_MODES)}, not {alpha_mode!r}")
    if material.doubleSided not in (None, True, False):
        raise fail("doubleSided must be true or false")
    if MATERIALS_UNLIT in extensions:
        _object(extensions[MATERIALS_UNLIT], f"extensions.{MATERIALS_UNLIT}", fail)
    normal = material.normalTexture
    occlusion = material.occlusionTexture

    def slot(name: str, info: Any) -> TextureRef | None:
        return _texture_ref(info, name, where, origin, textures, samplers, fail)

    return SurfaceMaterial(
        name=material.name or "",
        base_color=base_color,
        metallic=_number(pbr.metallicFactor, 1.0, "pbrMetallicRoughness.metallicFactor", fail, high=1.0),
        roughness=_number(pbr.roughnessFactor, 1.0, "pbrMetallicRoughness.roughnessFactor", fail, high=1.0),
        emissive=emissive,
        emissive_strength=_number(
            strength.get("emissiveStrength"), 1.0, f"{MATERIALS_EMISSIVE_STRENGTH}.emissiveStrength", fail
        ),
        normal_scale=_number(normal.scale if normal else None, 1.0, "normalTexture.scale", fail, low=-math.inf),
        occlusion_strength=_number(
            occlusion.strength if occlusion else None, 1.0, "occlusionTexture.strength", fail, high=1.0
        ),
        alpha_mode=alpha_mode,
        alpha_cutoff=_number(material.alphaCutoff, 0.5, "alphaCutoff", fail),
        double_sided=bool(material.doubleSided),
        unlit=MATERIALS_UNLIT in extensions,
        base_color_texture=slot("base_color", pbr.baseColorTexture),
        metallic_roughness_texture=slot("metallic_roughness", pbr.metallicRoughnessTexture),
        normal_texture=slot("normal", normal),
        occlusion_texture=slot("occlusion", occlusion),
        emissive_texture=slot("emissive", material.emissiveTexture),
    )


def uv_transform(
    offset: tuple[float, float] = (0.0, 0.0), rotation: float = 0.0, scale: tuple[float, float] = (1.0, 1.0)
) -> tuple[float, float, float, float, float, float]:
    """``KHR_texture_transform``'s T(offset) R(rotation) S(scale) as :class:`TextureRef`'s
    row-major 2 x 3 matrix.

    R(r) is ``[[cos r, sin r], [-sin r, cos r]]``: counter-clockwise as the image is seen (v
    down), the way the extension's README example reads ("offset [0, 1], rotation pi/2, scale
    0.5: the lower left quadrant, rotated clockwise 90 degrees") and viewers implement it. The
    README's GLSL snippet, taken literally (GLSL's mat3 constructor is column-major), is the
    transpose and does not give its own example; the example is what tests check."""
    cos, sin = math.cos(rotation), math.sin(rotation)
    (offset_u, offset_v), (scale_u, scale_v) = offset, scale
    return (cos * scale_u, sin * scale_v, offset_u, -sin * scale_u, cos * scale_v, offset_v)


def _texture_ref(
    info: Any,
    slot: str,
    where: str,
    origin: str | os.PathLike[str],
    textures: Sequence[pygltflib.Texture],
    samplers: Sequence[pygltflib.Sampler],
    fail: Callable[[str], InputError],
) -> TextureRef | None:
    """One slot's textureInfo, checked and resolved; None when there is none, or when its
    texture has no image extrutool can decode (then with a warning)."""
    if info is None:
        return None
    field = SLOT_FIELDS[slot]
    texture_index = info.index
    if not _is_index(texture_index) or texture_index >= len(textures):
        raise fail(f"{field}.index {texture_index!r} is not one of the asset's {len(textures)} texture(s)")
    tex_coord = _tex_coord(info.texCoord, f"{field}.texCoord", fail)
    transform, override = _texture_transform(info.extensions, f"{field}.extensions.{TEXTURE_TRANSFORM}", fail)
    texture = textures[texture_index]
    if texture_image(texture) is None:
        others = sorted(texture.extensions) if isinstance(texture.extensions, dict) else []
        images = f"only {', '.join(others)} images" if others else "no image"
        warnings.warn(
            f"{origin}: {where}: {field} uses texture {texture_index}, which has {images}; extrutool decodes "
            "PNG, JPEG and WebP, so the preview draws the material without it",
            ExtrutoolWarning,
            stacklevel=3,
        )
        return None
    wrap, filters = _sampling(texture, texture_index, samplers, fail)
    return TextureRef(texture_index, tex_coord if override is None else override, transform, wrap, filters)


def _texture_transform(
    extensions: Any, where: str, fail: Callable[[str], InputError]
) -> tuple[tuple[float, float, float, float, float, float], int | None]:
    """A textureInfo's ``KHR_texture_transform`` as (matrix, texCoord override or None)."""
    if not isinstance(extensions, dict) or extensions.get(TEXTURE_TRANSFORM) is None:
        return IDENTITY_UV_TRANSFORM, None
    data = _object(extensions[TEXTURE_TRANSFORM], where, fail)
    offset = finite_numbers(data.get("offset", [0.0, 0.0]), 2)
    scale = finite_numbers(data.get("scale", [1.0, 1.0]), 2)
    if offset is None:
        raise fail(f"{where}.offset must be 2 finite numbers")
    if scale is None:
        raise fail(f"{where}.scale must be 2 finite numbers")
    rotation = _number(data.get("rotation"), 0.0, f"{where}.rotation", fail, low=-math.inf)
    override = data.get("texCoord")
    override = None if override is None else _tex_coord(override, f"{where}.texCoord", fail)
    return uv_transform((float(offset[0]), float(offset[1])), rotation, (float(scale[0]), float(scale[1]))), override


def _sampling(
    texture: pygltflib.Texture, texture_index: int, samplers: Sequence[pygltflib.Sampler], fail
) -> tuple[tuple[int, int], tuple[int | None, int | None]]:
    """A texture's wrap modes and filters, from its sampler (REPEAT and none without one)."""
    if texture.sampler is None:
        return (REPEAT, REPEAT), (None, None)
    if not _is_index(texture.sampler) or texture.sampler >= len(samplers):
        raise fail(f"texture {texture_index}'s sampler {texture.sampler!r} is not one of the asset's {len(samplers)}")
    sampler = samplers[texture.sampler]
    where = f"texture {texture_index}'s sampler {texture.sampler}"
    wrap = []
    for name, value in (("wrapS", sampler.wrapS), ("wrapT", sampler.wrapT)):
        value = REPEAT if value is None else value
        if value not in WRAP_MODES or isinstance(value, bool):
            raise fail(f"{where}: {name} {value!r} is not a glTF wrap mode ({', '.join(map(str, WRAP_MODES))})")
        wrap.append(value)
    filters = []
    for name, value, allowed in (
        ("magFilter", sampler.magFilter, MAG_FILTERS),
        ("minFilter", sampler.minFilter, MIN_FILTERS),
    ):
        if value is not None and (value not in allowed or isinstance(value, bool)):
            raise fail(f"{where}: {name} {value!r} is not a glTF {name} ({', '.join(map(str, allowed))})")
        filters.append(value)
    return (wrap[0], wrap[1]), (filters[0], filters[1])


def _tex_coord(value: Any, where: str, fail: Callable[[str], InputError]) -> int:
    value = 0 if value is None else value
    if not _is_index(value) or value >= MAX_UV_SETS:
        raise fail(f"{where} must be 0 to {MAX_UV_SETS - 1} (TEXCOORD_0 to TEXCOORD_{MAX_UV_SETS - 1}), not {value!r}")
    return value


def _number(
    value: Any, default: float, where: str, fail: Callable[[str], InputError], low: float = 0.0, high: float = math.inf
) -> float:
    """``value`` (``default`` when absent) as a float within [low, high]."""
    if value is None:
        return default
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not low <= value <= high:
        if math.isinf(low):
            wanted = "a finite number"
        elif math.isinf(high):
            wanted = f"a number >= {low:g}"
        else:
            wanted = f"a number in [{low:g}, {high:g}]"
        raise fail(f"{where} must be {wanted}, not {value!r}")
    return float(value)


def _unit_numbers(value: Any, default: tuple[float, ...]) -> tuple[float, ...] | None:
    """``value`` (``default`` when absent) as len(default) numbers in [0, 1]; None if not."""
    if value is None:
        return default
    numbers = finite_numbers(value, len(default))
    if numbers is None or not ((numbers >= 0.0) & (numbers <= 1.0)).all():
        return None
    return tuple(float(v) for v in numbers)


def _object(value: Any, where: str, fail: Callable[[str], InputError]) -> dict:
    """A JSON object of the material's extensions (an empty one when absent)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise fail(f"{where} must be a JSON object")
    return value


def _is_index(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0
