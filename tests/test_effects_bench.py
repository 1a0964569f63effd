"""bench effects' material and extrusion rows: each variant scene turns on the feature it is named
for and nothing else, and draws what that feature must draw (checked against what the glTF
material model and the plain surface give, not against the bench's own output)."""

from dataclasses import fields, replace

import numpy as np
import pytest

from extrutool.baking.charts import MAX_DISTANCE, chart_labels
from extrutool.bench import effects_bench
from extrutool.bench.variants import VariantRenderer
from extrutool.gltf.materials import TEXTURE_SLOTS
from extrutool.render.features import DEFAULT_REFINE_STEPS
from extrutool.render.options import RenderOptions, default_light
from extrutool.render.renderer import features_for

#: What each scene's feature key must differ in from the plain scene's, written out by hand.
EXPECTED_KEYS = {
    "plain": {},
    "outward": {"outward": True, "refine": DEFAULT_REFINE_STEPS},  # bisection comes with it
    "base colour": {"textures": ("base_color",), "uv_sets": 1},
    "all textures": {"textures": TEXTURE_SLOTS, "uv_sets": 1},  # no TANGENT: derived frames
    "metallic-roughness": {"textures": ("metallic_roughness",), "uv_sets": 1},
    "occlusion": {"textures": ("occlusion",), "uv_sets": 1},
    "emissive": {"textures": ("emissive",), "uv_sets": 1},
    "second UV set": {"textures": ("base_color",), "uv_sets": 2},  # TEXCOORD_1 passed as well
    "normal": {"textures": ("normal",), "uv_sets": 1},
    "normal, tangents": {"textures": ("normal",), "uv_sets": 1, "vertex_tangents": True},
    "vertex colours": {"vertex_colors": True},
    "mask": {"textures": ("base_color",), "uv_sets": 1, "alpha_mode": "MASK"},
    "blend": {"textures": ("base_color",), "uv_sets": 1, "alpha_mode": "BLEND"},
    "unlit": {"unlit": True, "lights": 0},
    "floor": {"floor": True},
    "charts": {"charts": True},
}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("effects")
    plain = effects_bench._scene("shapes", 0.0, folder)
    grown = effects_bench._scene("shapes", effects_bench.OUTWARD_TEXELS, folder)
    return effects_bench.variant_scenes(plain, grown)


def _key_changes(scene, plain_key) -> dict:
    key = features_for(scene.primitives[0], RenderOptions(size=(8, 8)))
    return {f.name: getattr(key, f.name) for f in fields(key) if getattr(key, f.name) != getattr(plain_key, f.name)}


def test_each_variant_scene_turns_on_its_feature_alone(scenes):
    plain_key = features_for(scenes["plain"].primitives[0], RenderOptions(size=(8, 8)))
    assert plain_key.extrusion and not plain_key.textures  # the no-effect frame's key
    assert {variant.scene for variant in effects_bench.variants(((0.0, 0.0, 1.0),))} == set(EXPECTED_KEYS)
    for name, expected in EXPECTED_KEYS.items():
        assert _key_changes(scenes[name], plain_key) == expected, name


def test_a_plain_scene_that_reads_a_texture_is_refused(scenes):
    # apply()'s fallback textures, had the loader kept them, would make the no-effect row a
    # textured one (and the bare march's image another): the bench says so instead.
    textured = scenes["base colour"]
    with pytest.raises(RuntimeError, match="plain scene"):
        effects_bench.variant_scenes(textured, scenes["outward"])


def test_the_one_chart_map_is_one_chart_read_as_the_baker_writes_it():
    pixels = effects_bench.one_chart_map()
    assert pixels.dtype == np.uint8 and pixels.shape == (1024, 1024, 4)
    assert (chart_labels(pixels) == 1).all()  # chart 0, number + 1
    assert (pixels[..., 2] == MAX_DISTANCE).all() and (pixels[..., 3] == 255).all()


def test_material_textures_are_rgba8_and_their_normals_unit_length():
    textures = effects_bench.material_textures(64)
    assert all(image.dtype == np.uint8 and image.shape == (64, 64, 4) for image in textures.values())
    normal = textures[effects_bench.NORMAL][..., :3] / 255.0 * 2.0 - 1.0
    assert np.allclose(np.linalg.norm(normal, axis=-1), 1.0, atol=0.02)
    assert (normal[..., 2] > 0.5).all()  # tangent space: every normal leans out of the surface
    alpha = textures[effects_bench.BASE_COLOR_ALPHA][..., 3]
    assert set(np.unique(alpha)) == {64, 255} and abs((alpha == 255).mean() - 0.5) < 0.01


def _srgb_level(linear: float) -> int:
    encoded = 12.92 * linear if linear <= 0.0031308 else 1.055 * linear ** (1 / 2.4) - 0.055
    return round(encoded * 255)


def test_variant_scenes_draw_what_their_feature_must(scenes, gl):
    screen = (160, 120)
    camera = effects_bench._camera(screen)
    options = RenderOptions(size=screen, camera=camera, light=default_light(camera))
    images = {}
    for name, scene in scenes.items():
        with VariantRenderer(scene) as renderer:
            images[name] = renderer.render(options).image
    (primitive,) = scenes["plain"].primitives
    surface_only = replace(scenes["plain"], primitives=(replace(primitive, extrusion=None, map_pixels=None),))
    with VariantRenderer(surface_only) as renderer:
        plane = renderer.render(options).image[..., 3] > 0

    plain = images["plain"]
    covered = plain[..., 3] > 0
    assert 500 < covered.sum() < plane.sum()  # the shapes' tops and walls, the rest cut out

    # Exactly the no-effect image: a chart map that stops nothing.
    assert np.array_equal(images["charts"], plain)
    # Colours of 1.0 multiply by one, to within the interpolation's rounding (an attribute read
    # from the wrong place, or left unbound and black, would be far off).
    assert np.array_equal(images["vertex colours"][..., 3], plain[..., 3])
    assert np.abs(images["vertex colours"].astype(int) - plain).max() <= 1
    # Textures change the colours, not which pixels are drawn.
    textured = ("base colour", "all textures", "metallic-roughness", "occlusion", "emissive", "second UV set")
    for name in (*textured, "normal", "normal, tangents"):
        assert np.array_equal(images[name][..., 3] > 0, covered), name
        changed = np.any(images[name][..., :3] != plain[..., :3], axis=-1)
        # The emissive texture is black on half its squares: there it adds nothing.
        assert changed[covered].mean() > (0.3 if name == "emissive" else 0.5), name
    # Occlusion only takes ambient light away, emission only adds light (to within a level of
    # rounding), the rest of the shading as it was.
    assert (images["occlusion"][covered][:, :3].astype(int) <= plain[covered][:, :3].astype(int) + 1).all()
    assert (images["emissive"][covered][:, :3].astype(int) >= plain[covered][:, :3].astype(int) - 1).all()
    # TEXCOORD_1 is TEXCOORD_0 scaled: the same texture read through TEXCOORD_0 with that scale as a
    # KHR_texture_transform draws the same image (walls included, through the Jacobian), and one
    # read from TEXCOORD_0 unscaled (the set ignored) draws another.
    on_first = scenes["base colour"].primitives[0]
    scale = effects_bench.SECOND_UV_SCALE
    transformed = replace(
        on_first.material,
        base_color_texture=replace(on_first.material.base_color_texture, transform=(scale, 0, 0, 0, scale, 0)),
    )
    with VariantRenderer(
        replace(scenes["base colour"], primitives=(replace(on_first, material=transformed),))
    ) as renderer:
        scaled_on_first = renderer.render(options).image
    second = images["second UV set"]
    assert np.abs(second.astype(int) - scaled_on_first).max() <= 1
    assert np.any(second[..., :3] != images["base colour"][..., :3], axis=-1)[covered].mean() > 0.5
    # On a plane whose UVs run along x and -y, TANGENT (+x, w = 1) and the frame derived from
    # screen derivatives are the same frame.
    assert np.array_equal(images["normal"], images["normal, tangents"])
    assert not np.array_equal(images["all textures"], images["base colour"])
    # Unlit: the base colour factor as it is, sRGB-encoded, on every drawn pixel.
    unlit = images["unlit"]
    assert np.array_equal(unlit[..., 3] > 0, covered)
    base = primitive.material.base_color
    assert (unlit[covered][:, :3] == [_srgb_level(c) for c in base[:3]]).all()
    # MASK discards the squares whose alpha (0.25) is under the cutoff: a part of the pixels only.
    masked = images["mask"][..., 3] > 0
    assert not (masked & ~covered).any() and 0.2 < masked.sum() / covered.sum() < 0.8
    assert (images["mask"][masked][:, 3] == 255).all()
    # BLEND: every drawn pixel's alpha is the texture's, filtered, between its 0.25 and 1.
    blended = images["blend"][..., 3]
    assert np.array_equal(blended > 0, covered)
    drawn = blended[covered]
    assert drawn.min() == 64 and drawn.max() == 255 and ((drawn == 64) | (drawn == 255)).mean() > 0.5
    # The floor: every pixel of the plane is drawn, as the plain surface draws it.
    assert np.array_equal(images["floor"][..., 3] > 0, plane)
