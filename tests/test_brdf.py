"""The preview's glTF shading against a CPU ground truth (docs/rendering.md, "Shading: glTF
materials"): each scene is written as glTF, rendered by ``extrutool.preview`` and compared per
pixel, in 8-bit sRGB levels, with ``tests/brdf_reference.py``'s numpy ray cast and shading of
the same arrays. The issue's target: mean absolute error at most 1/255 and no pixel more than
4/255 off, away from silhouettes. A failing comparison writes actual, expected and difference
images under tmp_path and names them.

The reference's own tests come first: hand-worked values, texture sampling, the camera, and that
a slightly wrong reference misses the tolerance (so agreeing with it means something)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

import extrutool
from extrutool.core.camera import Camera
from extrutool.core.images import write_image

from .brdf_reference import (
    CLAMP_TO_EDGE,
    GROUND,
    LINEAR,
    MIRRORED_REPEAT,
    NEAREST,
    REPEAT,
    SKY,
    Material,
    PbrScene,
    ReferenceImage,
    Texture,
    TextureSlot,
    agreement,
    apply_uv_transform,
    cast,
    render_reference,
    sample,
    srgb_decode,
    srgb_encode,
    surface_at,
    uv_transform,
)
from .conftest import deliberately_invalid
from .pbr_assets import normal_texture, quad, random_texture, uv_sphere, write_scene

SIZE = (128, 128)
#: In 8-bit levels. Measured over every scene: MAE 0.00-0.40 (the most with a BLEND layer and
#: with normal textures), max 0-2. The issue's target was MAE 1 and max 4, which a key light
#: 1.5% too bright passes on the lit scenes; these catch it.
MEAN_LEVELS = 0.5
MAX_LEVELS = 3.0
MIN_COVERED = 2500  # compared pixels a scene must cover, so that a comparison says something

SPHERE_CAMERA = Camera(eye=(0.0, 0.3, 3.0), target=(0.0, 0.0, 0.0))
PLANE_CAMERA = Camera(eye=(0.45, 0.35, 2.8), target=(0.0, 0.0, 0.0))
KEY_LIGHT = (-0.4, 0.6, 0.7)
SECOND_LIGHT = (0.75, -0.15, 0.6)
#: A plane tilted towards the key light's side, about 100 pixels across.
TILTED = {"u_axis": (1.5, 0.0, -0.25), "up_axis": (0.0, 1.5, 0.2)}


@dataclass(frozen=True)
class Case:
    scene: PbrScene
    camera: Camera = SPHERE_CAMERA
    lights: tuple[tuple[float, float, float], ...] = (KEY_LIGHT,)


def _sphere(material: Material, **options) -> Case:
    return Case(PbrScene((uv_sphere(material, **options),)))


def _plane(material: Material, *, lights=(KEY_LIGHT,), **options) -> Case:
    return Case(PbrScene((quad(material, **TILTED, **options),)), PLANE_CAMERA, lights)


def _metallic_roughness_texture() -> Texture:
    texture = random_texture(21)
    pixels = texture.pixels.copy()
    # Roughness (G) kept from 0.25 up: a near-mirror texel would put a pixel-sharp highlight
    # wherever the light's reflection falls, which compares nothing but rasterisation.
    pixels[..., 1] = 64 + (pixels[..., 1].astype(np.int64) * 191) // 255
    return Texture(pixels)


def _mask_case() -> Case:
    cut_out = Material(
        base_color=(0.9, 0.95, 1.0, 1.0),
        metallic=0.0,
        roughness=0.6,
        alpha_mode="MASK",
        alpha_cutoff=0.45,
        base_color_texture=TextureSlot(random_texture(31, alpha=(0, 255))),
    )
    behind = Material(base_color=(0.2, 0.6, 0.3, 1.0), metallic=0.0, roughness=0.8)
    front = quad(cut_out, centre=(0.0, 0.0, 0.2), **TILTED)
    back = quad(behind, centre=(0.55, -0.2, -0.35), u_axis=(1.3, 0.0, 0.0), up_axis=(0.0, 1.3, 0.0))
    return Case(PbrScene((front, back)), PLANE_CAMERA)


def _blend_case() -> Case:
    glass = Material(
        base_color=(1.0, 0.9, 0.8, 0.8),
        metallic=0.0,
        roughness=0.4,
        alpha_mode="BLEND",
        base_color_texture=TextureSlot(random_texture(41, alpha=(130, 255))),
    )
    behind = Material(base_color=(0.8, 0.3, 0.2, 1.0), metallic=0.0, roughness=0.5)
    front = quad(glass, centre=(0.0, 0.0, 0.2), u_axis=(1.4, 0.0, 0.0), up_axis=(0.0, 1.4, 0.0))
    sphere = uv_sphere(behind, radius=0.45, centre=(0.35, 0.15, -0.6))
    return Case(PbrScene((sphere, front)), Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0)))


def _double_sided_case() -> Case:
    # Both quads face away from the camera (normal -Z): the double-sided one shows its back,
    # lit with the flipped normal; the single-sided one is culled.
    facing_away = {"u_axis": (-0.8, 0.0, 0.0), "up_axis": (0.0, 1.4, 0.0)}
    two_sided = Material(
        base_color=(0.9, 0.8, 0.6, 1.0),
        metallic=0.0,
        roughness=0.45,
        double_sided=True,
        base_color_texture=TextureSlot(random_texture(51)),
    )
    one_sided = Material(base_color=(0.3, 0.3, 0.9, 1.0), metallic=0.0, roughness=0.5)
    left = quad(two_sided, centre=(-0.45, 0.0, 0.0), **facing_away)
    right = quad(one_sided, centre=(0.45, 0.0, 0.0), **facing_away)
    return Case(PbrScene((left, right)), Camera(eye=(0.0, 0.2, 3.0), target=(0.0, 0.0, 0.0)))


def _dielectric_glossy() -> Case:
    return _sphere(Material(base_color=(0.7, 0.15, 0.1, 1.0), metallic=0.0, roughness=0.3))


SCENES: dict[str, Callable[[], Case]] = {
    # Factors only.
    "dielectric-rough": lambda: _sphere(Material(base_color=(0.8, 0.8, 0.8, 1.0), metallic=0.0, roughness=1.0)),
    "dielectric-glossy": _dielectric_glossy,
    "metal-gold": lambda: _sphere(Material(base_color=(1.0, 0.77, 0.34, 1.0), metallic=1.0, roughness=0.35)),
    "metal-mirror-clamped": lambda: _sphere(Material(base_color=(0.95, 0.95, 0.95, 1.0), metallic=1.0, roughness=0.0)),
    "half-metal-two-lights": lambda: replace(
        _sphere(Material(base_color=(0.3, 0.5, 0.8, 1.0), metallic=0.5, roughness=0.6)),
        lights=(KEY_LIGHT, SECOND_LIGHT),
    ),
    # Each texture slot on its own.
    "base-color-texture": lambda: _plane(
        Material(
            base_color=(0.9, 1.0, 0.8, 1.0),
            metallic=0.0,
            roughness=0.5,
            base_color_texture=TextureSlot(random_texture(11)),
        )
    ),
    "metallic-roughness-texture": lambda: _plane(
        Material(
            base_color=(0.9, 0.6, 0.3, 1.0),
            metallic=1.0,
            roughness=1.0,
            metallic_roughness_texture=TextureSlot(_metallic_roughness_texture()),
        )
    ),
    "normal-texture-tangents-sphere": lambda: _sphere(
        Material(
            base_color=(0.75, 0.75, 0.7, 1.0),
            metallic=0.0,
            roughness=0.45,
            normal_scale=0.8,
            normal_texture=TextureSlot(normal_texture(61, (16, 8))),
        ),
        tangents=True,
    ),
    "normal-texture-mirrored-tangents": lambda: _plane(
        Material(
            base_color=(0.75, 0.75, 0.7, 1.0),
            metallic=0.0,
            roughness=0.45,
            normal_scale=1.3,
            normal_texture=TextureSlot(normal_texture(62)),
        ),
        tangents=True,
        mirror_u=True,
    ),
    "occlusion-texture": lambda: _plane(
        Material(
            base_color=(0.85, 0.85, 0.85, 1.0),
            metallic=0.0,
            roughness=0.7,
            occlusion_strength=0.6,
            occlusion_texture=TextureSlot(random_texture(71)),
        ),
        lights=((0.9, 0.1, 0.35),),  # grazing: the ambient, which occlusion scales, shows
    ),
    "emissive-strength-texture": lambda: _plane(
        Material(
            base_color=(0.1, 0.1, 0.1, 1.0),
            metallic=0.0,
            roughness=0.8,
            emissive=(0.3, 0.25, 0.2),
            emissive_strength=2.5,
            emissive_texture=TextureSlot(random_texture(81)),
        )
    ),
    # Samplers and UV transforms.
    "texture-transform-repeat": lambda: _plane(
        Material(
            base_color=(1.0, 1.0, 1.0, 1.0),
            metallic=0.0,
            roughness=0.6,
            base_color_texture=TextureSlot(
                random_texture(91, wrap=(REPEAT, REPEAT)), offset=(0.25, -0.1), rotation=0.4, scale=(2.0, 1.5)
            ),
        )
    ),
    "texture-transform-clamp-mirror": lambda: _plane(
        Material(
            base_color=(1.0, 1.0, 1.0, 1.0),
            metallic=0.0,
            roughness=0.6,
            base_color_texture=TextureSlot(
                random_texture(92, wrap=(CLAMP_TO_EDGE, MIRRORED_REPEAT), mag_filter=LINEAR, min_filter=LINEAR),
                offset=(-0.4, -0.6),
                rotation=-0.25,
                scale=(1.8, 2.2),
            ),
        )
    ),
    "nearest-filter": lambda: _plane(
        Material(
            base_color=(1.0, 1.0, 1.0, 1.0),
            metallic=0.0,
            roughness=0.6,
            base_color_texture=TextureSlot(random_texture(93, mag_filter=NEAREST, min_filter=NEAREST)),
        )
    ),
    "second-uv-set": lambda: _plane(
        Material(
            base_color=(1.0, 1.0, 1.0, 1.0),
            metallic=0.0,
            roughness=0.6,
            emissive=(0.35, 0.35, 0.35),
            base_color_texture=TextureSlot(random_texture(101), tex_coord=1),
            # texCoord 0 in the textureInfo, 1 by KHR_texture_transform's override
            emissive_texture=TextureSlot(random_texture(102), tex_coord=0, transform_tex_coord=1),
        ),
        second_uvs=True,
    ),
    # Vertex colours, unlit, sides and alpha.
    "vertex-colors": lambda: _sphere(
        Material(base_color=(1.0, 0.9, 0.8, 1.0), metallic=0.0, roughness=0.5), colors=True
    ),
    "unlit": lambda: _sphere(
        Material(
            base_color=(0.9, 0.8, 1.0, 1.0),
            unlit=True,
            base_color_texture=TextureSlot(random_texture(111, (16, 8))),
        ),
        colors=True,
    ),
    "double-sided-back-faces": _double_sided_case,
    "mask-cutoff": _mask_case,
    "blend-over-opaque-and-background": _blend_case,
}

#: Scenes written without TANGENT and a normal map (the validator's one warning there).
DERIVED_TANGENTS = "normal-texture-derived-tangents"


def _derived_tangents_case() -> Case:
    material = Material(
        base_color=(0.75, 0.75, 0.7, 1.0),
        metallic=0.0,
        roughness=0.45,
        normal_scale=1.3,
        normal_texture=TextureSlot(normal_texture(62)),
    )
    # A square grid whose UV axes are orthogonal and equally long: every frame derived from
    # screen derivatives (dP/du and -dP/dv, or the UVs' surface gradients) is then exactly the
    # MikkTSpace frame TANGENT would give (dP/du, w = +1).
    u_axis = np.array([1.5, 0.0, -0.25])
    up_axis = np.array([0.0, 1.0, 0.0]) * np.linalg.norm(u_axis)
    return Case(PbrScene((quad(material, u_axis=tuple(u_axis), up_axis=tuple(up_axis)),)), PLANE_CAMERA)


# --- Helpers --------------------------------------------------------------------------------


def _difference_image(actual: np.ndarray, reference: ReferenceImage, error: np.ndarray) -> np.ndarray:
    """Error per pixel, 32 grey levels per 8-bit level (white: 8 levels or more), excluded
    pixels tinted blue."""
    grey = np.clip(error * 32.0, 0, 255).astype(np.uint8)
    image = np.stack([grey, grey, grey, np.full_like(grey, 255)], axis=-1)
    image[reference.excluded] = (40, 40, 110, 255)
    return image


def _assert_matches(actual: np.ndarray, reference: ReferenceImage, folder: Path, name: str) -> None:
    result = agreement(actual, reference)
    if result.covered_pixels >= MIN_COVERED and result.within(MEAN_LEVELS, MAX_LEVELS):
        return
    folder.mkdir(parents=True, exist_ok=True)
    images = [
        write_image(actual, folder / f"{name}-actual.png"),
        write_image(reference.image, folder / f"{name}-expected.png"),
        write_image(_difference_image(actual, reference, result.error), folder / f"{name}-diff.png"),
    ]
    worst = np.unravel_index(np.argmax(result.error), result.error.shape)
    detail = (
        f"{name}: {result.describe()} (target MAE <= {MEAN_LEVELS:g}, max <= {MAX_LEVELS:g}, at least "
        f"{MIN_COVERED} covered); worst pixel (row, column) {tuple(map(int, worst))}: render "
        f"{actual[worst].tolist()}, reference {reference.image[worst].tolist()}; images: " + ", ".join(map(str, images))
    )
    raise AssertionError(detail)


def _render(case: Case, path: Path) -> np.ndarray:
    return extrutool.preview(path, camera=case.camera, light=list(case.lights), size=SIZE)


def _reference(case: Case, **wrong) -> ReferenceImage:
    return render_reference(case.scene, case.camera, case.lights, SIZE, **wrong)


@functools.cache
def _scene_reference(name: str) -> ReferenceImage:
    """The right reference of a named scene (made once: the mistakes' tests compare with it too)."""
    return _reference(_derived_tangents_case() if name == DERIVED_TANGENTS else SCENES[name]())


def _changed(case: Case, number: int = 0, *, slot: str | None = None, **changes) -> Case:
    """``case`` with primitive ``number``'s material (or, with ``slot``, that texture slot)
    changed: a deliberate mistake."""
    primitives = list(case.scene.primitives)
    primitive = primitives[number]
    material = primitive.material
    if slot is None:
        material = replace(material, **changes)
    else:
        material = replace(material, **{f"{slot}_texture": replace(getattr(material, f"{slot}_texture"), **changes)})
    primitives[number] = replace(primitive, material=material)
    return replace(case, scene=PbrScene(tuple(primitives)))


def _texture_changed(case: Case, slot: str, change: Callable[[Texture], Texture]) -> Case:
    texture = getattr(case.scene.primitives[0].material, f"{slot}_texture").texture
    return _changed(case, slot=slot, texture=change(texture))


def _pixels_changed(case: Case, slot: str, change: Callable[[np.ndarray], np.ndarray]) -> Case:
    return _texture_changed(
        case, slot, lambda texture: replace(texture, pixels=np.ascontiguousarray(change(texture.pixels)))
    )


def _primitive_changed(case: Case, **changes) -> Case:
    return replace(case, scene=PbrScene((replace(case.scene.primitives[0], **changes), *case.scene.primitives[1:])))


#: Per scene, a mistake a renderer could make in what that scene is there to test; each must
#: move the image past the tolerance, or the scene would not catch it.
MISTAKES: dict[str, tuple[str, Callable[[Case], Case]]] = {
    "dielectric-rough": (
        "the linear base colour factor decoded as if sRGB",
        lambda c: _changed(c, base_color=(*srgb_decode(np.array(c.scene.primitives[0].material.base_color[:3])), 1.0)),
    ),
    "dielectric-glossy": ("metallic 0.2 for 0", lambda c: _changed(c, metallic=0.2)),
    "metal-gold": ("metallic 0.8 for 1", lambda c: _changed(c, metallic=0.8)),
    "half-metal-two-lights": ("the second light dropped", lambda c: replace(c, lights=c.lights[:1])),
    "base-color-texture": ("the image upside down", lambda c: _pixels_changed(c, "base_color", lambda p: p[::-1])),
    "metallic-roughness-texture": (
        "metalness and roughness channels swapped",
        lambda c: _pixels_changed(c, "metallic_roughness", lambda p: p[..., [0, 2, 1, 3]]),
    ),
    "normal-texture-tangents-sphere": ("the normal map ignored", lambda c: _changed(c, normal_texture=None)),
    "normal-texture-mirrored-tangents": (
        "TANGENT's w ignored",
        lambda c: _primitive_changed(c, tangents=c.scene.primitives[0].tangents * [1.0, 1.0, 1.0, -1.0]),
    ),
    DERIVED_TANGENTS: (
        "the derived bitangent the wrong way (green flipped)",
        lambda c: _pixels_changed(
            c, "normal", lambda p: np.concatenate([p[..., :1], 255 - p[..., 1:2], p[..., 2:]], axis=-1)
        ),
    ),
    "occlusion-texture": ("occlusion strength 1 for 0.6", lambda c: _changed(c, occlusion_strength=1.0)),
    "emissive-strength-texture": ("emissive strength ignored", lambda c: _changed(c, emissive_strength=1.0)),
    "texture-transform-repeat": ("rotation the other way", lambda c: _changed(c, slot="base_color", rotation=-0.4)),
    "texture-transform-clamp-mirror": (
        "REPEAT for CLAMP_TO_EDGE and MIRRORED_REPEAT",
        lambda c: _texture_changed(c, "base_color", lambda t: replace(t, wrap=(REPEAT, REPEAT))),
    ),
    "nearest-filter": (
        "LINEAR for NEAREST",
        lambda c: _texture_changed(c, "base_color", lambda t: replace(t, mag_filter=LINEAR)),
    ),
    "second-uv-set": (
        "KHR_texture_transform's texCoord override ignored",
        lambda c: _changed(c, slot="emissive", transform_tex_coord=None),
    ),
    "vertex-colors": ("COLOR_0 ignored", lambda c: _primitive_changed(c, colors=None)),
    "unlit": ("KHR_materials_unlit ignored", lambda c: _changed(c, unlit=False, metallic=0.0)),
    "double-sided-back-faces": ("back faces culled", lambda c: _changed(c, double_sided=False)),
    "mask-cutoff": ("the cutoff 0.55 for 0.45", lambda c: _changed(c, alpha_cutoff=0.55)),
    "blend-over-opaque-and-background": ("drawn opaque", lambda c: _changed(c, 1, alpha_mode="OPAQUE")),
}


# --- The reference on its own ---------------------------------------------------------------


def test_a_grey_dielectric_facing_light_and_eye_has_the_hand_worked_value():
    # A plane facing +Z, seen and lit straight on at the image's centre pixel (129 x 129: pixel
    # 64 is on the axis): N = V = L = H, so NdotL = NdotV = NdotH = VdotH = 1.
    material = Material(base_color=(0.5, 0.5, 0.5, 1.0), metallic=0.0, roughness=1.0)
    case = Case(PbrScene((quad(material),)), Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0)), ((0.0, 0.0, 1.0),))
    reference = render_reference(case.scene, case.camera, case.lights, (129, 129))
    # c_diff = 0.5, f0 = 0.04, F = f0; alpha = 1: D = 1 / pi, Vis = 1 / ((1 + 1)(1 + 1)) = 1/4.
    key = 2.6 * ((1 - 0.04) * 0.5 / math.pi + 0.04 * (1 / math.pi) * 0.25)
    # hemi(N) = hemi(R) = mix(0.10, 0.35, 0.5) = 0.225 (N.y = 0). EnvBRDFApprox at roughness 1,
    # NdotV 1: r = (0, 0.015, 0.468, -0.018), a = min(0, 2^-9.28) * 0 + 0.015 = 0.015,
    # A = -1.04 * 0.015 + 0.468 = 0.4524, B = 1.04 * 0.015 - 0.018 = -0.0024.
    ambient = 0.5 * 0.225 + 0.225 * (0.04 * 0.4524 - 0.0024)
    expected = key + ambient
    assert reference.linear[64, 64] == pytest.approx([expected] * 3, abs=1e-9)
    encoded = 1.055 * expected ** (1 / 2.4) - 0.055
    assert reference.image[64, 64].tolist() == [round(encoded * 255)] * 3 + [255]


def test_a_smooth_metal_sphere_reflects_the_sky_and_is_never_black():
    # Lit from straight behind, so no compared pixel sees the key light: what shows is the
    # hemisphere ambient's specular part, hemi(R) (f0 A + B), with f0 = 1.
    material = Material(base_color=(1.0, 1.0, 1.0, 1.0), metallic=1.0, roughness=0.03)
    case = Case(PbrScene((uv_sphere(material),)), Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0)))
    reference = render_reference(case.scene, case.camera, ((0.0, 0.0, -1.0),), SIZE)
    compared = reference.covered & ~reference.excluded
    grey = reference.linear[..., 0]
    # At the centre R = V: hemi = 0.225; A + B = 0.9835 at roughness 0.03, NdotV 1 (worked as above).
    assert grey[63:65, 63:65] == pytest.approx(0.225 * 0.9835, abs=5e-3)
    # Nothing reflects more than the sky gives, or less than a fair share of the ground.
    assert grey[compared].max() <= SKY + 1e-9
    assert grey[compared].min() >= 0.5 * GROUND
    rows = np.arange(SIZE[1])[:, None] * np.ones(SIZE[0])
    upper, lower = grey[compared & (rows < 40)], grey[compared & (rows > 88)]
    assert upper.mean() > lower.mean() + 0.05  # the sky is above, the ground below


def test_textures_are_read_at_texel_centres_with_row_zero_at_v_zero():
    texture = random_texture(3, (4, 2))
    rows, columns = np.mgrid[0:2, 0:4]
    centres = np.stack([(columns + 0.5) / 4, (rows + 0.5) / 2], axis=-1)
    for filtered in (texture, replace(texture, mag_filter=NEAREST)):
        assert sample(filtered, centres) == pytest.approx(texture.pixels / 255.0, abs=1e-12)
    # Half-way between two texels of a row: their mean (bilinear), the first (nearest).
    between = np.array([[0.25, 0.25]])
    assert sample(texture, between)[0] == pytest.approx(texture.pixels[0, :2].mean(axis=0) / 255.0)
    assert sample(replace(texture, mag_filter=NEAREST), between - 1e-9)[0] == pytest.approx(texture.pixels[0, 0] / 255)


def test_wrap_modes_repeat_mirror_and_clamp():
    uv = np.random.default_rng(5).uniform(0.0, 1.0, size=(50, 2))
    repeat = random_texture(4, (4, 4))
    assert sample(repeat, uv + np.array([1.0, -2.0])) == pytest.approx(sample(repeat, uv))
    mirror = replace(repeat, wrap=(MIRRORED_REPEAT, MIRRORED_REPEAT))
    assert sample(mirror, [2.0, 0.0] - uv) == pytest.approx(sample(mirror, uv))  # mirrored about u = 1
    assert sample(mirror, -uv) == pytest.approx(sample(mirror, uv))
    clamp = replace(repeat, wrap=(CLAMP_TO_EDGE, CLAMP_TO_EDGE))
    beyond = np.array([[1.4, 0.125], [-0.3, 0.875]])  # rows 0 and 3, past the last and first column
    assert sample(clamp, beyond) == pytest.approx(repeat.pixels[[0, 3], [3, 0]] / 255.0)


def test_srgb_textures_are_decoded_before_filtering():
    black_white = Texture(np.array([[[0, 0, 0, 255], [255, 255, 255, 255]]], np.uint8))
    middle = sample(black_white, np.array([[0.5, 0.5]]), srgb=True)[0]
    assert middle[:3] == pytest.approx([0.5] * 3)  # not decode(0.5) = 0.214
    assert middle[3] == 1.0


def test_srgb_curve_and_its_inverse():
    assert srgb_encode(np.array([0.0, 0.0031308, 1.0])) == pytest.approx([0.0, 0.04045, 1.0], abs=1e-6)
    values = np.linspace(0, 1, 101)
    assert srgb_decode(srgb_encode(values)) == pytest.approx(values, abs=1e-12)


def test_texture_transform_follows_the_extensions_example():
    # KHR_texture_transform: offset [0, 1], rotation pi/2, scale 0.5 uses the lower left
    # quadrant of the image, rotated.
    matrix = uv_transform((0.0, 1.0), math.pi / 2, (0.5, 0.5))
    corners = apply_uv_transform(matrix, np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    assert corners == pytest.approx(np.array([[0.0, 1.0], [0.0, 0.5], [0.5, 1.0], [0.5, 0.5]]), abs=1e-12)


def test_ray_hits_project_back_onto_their_pixel_centres():
    primitive = uv_sphere(Material())
    camera = SPHERE_CAMERA.with_clip_planes(np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]))
    hits = cast(primitive, camera, SIZE)
    surface = surface_at(primitive, hits)
    clip = np.c_[surface.position, np.ones(len(surface.position))] @ camera.view_projection(1.0).T
    ndc = clip[:, :2] / clip[:, 3:]
    column = (ndc[:, 0] + 1) / 2 * SIZE[0] - 0.5
    row = (1 - ndc[:, 1]) / 2 * SIZE[1] - 0.5  # image row 0 at the top
    assert np.c_[row, column] == pytest.approx(np.stack(np.divmod(surface.pixels, SIZE[0]), axis=1), abs=1e-6)
    # The top of the sphere is in the image's upper rows; the hit points are on the mesh.
    assert row[surface.position[:, 1] > 0.5].max() < SIZE[1] / 2
    distance = np.linalg.norm(surface.position, axis=1)
    assert ((distance <= 0.8 + 1e-6) & (distance > 0.8 * 0.996)).all()  # on the flat facets inside the sphere


def test_interpolated_uvs_are_the_planes_own():
    # On a flat grid UVs are affine in the position: the hit's interpolated UV is exact.
    plane = quad(Material(), **TILTED)
    hits = cast(plane, PLANE_CAMERA, SIZE)
    surface = surface_at(plane, hits)
    # position = (u - 0.5) u_axis + (0.5 - v) up_axis (the quad is centred on the origin)
    axes = np.stack([TILTED["u_axis"], TILTED["up_axis"]], axis=1)
    along, up = np.linalg.lstsq(axes, surface.position.T, rcond=None)[0]
    assert surface.uvs[0] == pytest.approx(np.c_[along + 0.5, 0.5 - up], abs=1e-5)
    assert hits.hit.sum() > 5000


@pytest.mark.parametrize(
    "wrong",
    [
        {"material_override": lambda m: replace(m, roughness=m.roughness + 0.2)},
        {"encode": lambda linear: np.clip(linear, 0.0, 1.0)},  # no sRGB encode
    ],
    ids=["roughness-off-by-0.2", "no-srgb-encode"],
)
def test_a_wrong_reference_misses_the_tolerance(wrong):
    case = _dielectric_glossy()
    right, off = _reference(case), _reference(case, **wrong)
    result = agreement(off.image, right)
    assert result.covered_pixels >= MIN_COVERED
    assert not result.within(MEAN_LEVELS, MAX_LEVELS), result.describe()


@pytest.mark.parametrize("name", list(MISTAKES))
def test_each_scene_catches_the_mistake_it_is_there_for(name):
    what, mistake = MISTAKES[name]
    case = _derived_tangents_case() if name == DERIVED_TANGENTS else SCENES[name]()
    result = agreement(_reference(mistake(case)).image, _scene_reference(name))
    assert not result.within(MEAN_LEVELS, MAX_LEVELS), f"{name}: {what} passes: {result.describe()}"


def test_an_unclamped_roughness_loses_the_mirrors_highlight():
    case = SCENES["metal-mirror-clamped"]()
    # Roughness 0 as given (1e-4 keeps the float maths finite): the lobe is too thin to show.
    right, unclamped = _scene_reference("metal-mirror-clamped"), _reference(case, min_roughness=1e-4)
    assert not agreement(unclamped.image, right).within(MEAN_LEVELS, MAX_LEVELS)


# --- The preview against the reference -------------------------------------------------------


@pytest.mark.parametrize("name", list(SCENES))
def test_the_preview_shades_as_the_reference(gl, tmp_path, name):
    case = SCENES[name]()
    actual = _render(case, write_scene(case.scene, tmp_path / f"{name}.glb"))
    reference = _scene_reference(name)
    _assert_matches(actual, reference, tmp_path / "mismatch", name)
    if name.startswith("metal"):
        lit = actual[reference.covered & ~reference.excluded][:, :3]
        assert lit.mean() > 60, f"{name}: a metal must reflect the sky, not go black"


def test_the_preview_derives_tangents_where_the_mesh_has_none(gl, gltf_validator, tmp_path):
    case = _derived_tangents_case()
    path = deliberately_invalid(write_scene(case.scene, tmp_path / f"{DERIVED_TANGENTS}.glb"))
    # Valid glTF; the validator's only remark is the expected one: the viewer must make the
    # tangent space itself, which is what this test is about.
    issues = gltf_validator(path)["issues"]
    codes = {message["code"] for message in issues["messages"] if message["severity"] <= 1}
    assert issues["numErrors"] == 0 and codes == {"MESH_PRIMITIVE_GENERATED_TANGENT_SPACE"}, issues["messages"]
    actual = _render(case, path)
    _assert_matches(actual, _scene_reference(DERIVED_TANGENTS), tmp_path / "mismatch", DERIVED_TANGENTS)


def test_the_preview_with_a_wrong_reference_misses_the_tolerance(gl, tmp_path):
    # The same scene as test_a_wrong_reference_misses_the_tolerance, against the render: the
    # comparison can tell a 0.2 roughness error from the right shading.
    case = _dielectric_glossy()
    actual = _render(case, write_scene(case.scene, tmp_path / "dielectric-glossy.glb"))
    wrong = _reference(case, material_override=lambda m: replace(m, roughness=m.roughness + 0.2))
    assert not agreement(actual, wrong).within(MEAN_LEVELS, MAX_LEVELS)
