"""glTF 2.0 materials as the preview shades them: the metallic-roughness model's factors, its
texture slots (each with its UV set, ``KHR_texture_transform`` and sampler), alpha, and the
``KHR_materials_unlit`` and ``KHR_materials_emissive_strength`` extensions.

GL-free values: :mod:`extrutool.gltf.scene` reads them and the renderer turns the slots in use
into feature flags (a material without textures compiles no texture reads).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from extrutool.gltf.constants import REPEAT

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
#: The material's texture slots, in the order the shaders bind them.
TEXTURE_SLOTS = ("base_color", "metallic_roughness", "normal", "occlusion", "emissive")
#: UV sets a primitive's material textures may use (TEXCOORD_0 to TEXCOORD_3).
MAX_UV_SETS = 4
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
        return {
            slot: ref for slot in TEXTURE_SLOTS if (ref := getattr(self, f"{slot}_texture")) is not None
        }

    def uv_sets_used(self) -> int:
        """How many UV sets the textures need passed (1 + the highest ``tex_coord``; 0: none)."""
        return max((ref.tex_coord + 1 for ref in self.textures().values()), default=0)


SURFACE_MATERIAL_FIELDS = tuple(field.name for field in fields(SurfaceMaterial))
