"""Only the effects a scene calls for are compiled: every feature flag's code is absent from the
program unless its key asks for it, and different keys give different programs.

"Absent" is judged on what the compiler sees (the composed source run through a conditional
preprocessor), by a line that only that feature's code contains.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import pytest

from extrutool.render.features import RenderFeatures
from extrutool.render.programs import ProgramCache, compose

from .glsl_preprocess import active_lines

MARCH = RenderFeatures(extrusion=True)

#: Each flag (as set on top of the bare march) and how a line only its code compiles begins.
FEATURE_MARKERS = {
    "tiled": (replace(MARCH, tiled=True), "vec2 cell = floor(p.xy);"),
    "outward": (replace(MARCH, outward=True), "uniform float u_outward;"),
    "shadows": (
        replace(MARCH, shadows=True),
        "MarchHit blocker = march(",
    ),
    "refine": (replace(MARCH, outward=True, refine=4), "for (int k = 0; k < FEATURE_REFINE; ++k) {"),
    "non_square": (replace(MARCH, non_square=True), "#define TEXELS_PER_UNIT u_map_size\n"),
    "double_sided": (replace(MARCH, double_sided=True), "back = !gl_FrontFacing;"),
    "depth_write": (
        replace(MARCH, depth_write=True),
        "gl_FragDepth = max(min(",
    ),
    "stats": (replace(MARCH, stats=True), "frag_stats = vec4("),
    "debug_view": (replace(MARCH, debug_view="iterations"), "frag_color = vec4(heat("),
    "technique": (replace(MARCH, technique="relief"), "MarchHit hit = heightfield_march("),
    "wall_normals": (replace(MARCH, wall_normals="texel"), "hit.gradient = texel.rg;"),
    "floor": (replace(MARCH, floor=True), "hit.on_floor = true;"),
    "charts": (replace(MARCH, charts=True), "ChartTexel here = chart_at("),
    # The material's: a material without textures, vertex colours or alpha compiles none of it.
    "textures": (replace(MARCH, textures=("base_color",), uv_sets=1), "vec4 base = read_slot(u_base_color_texture"),
    "uv_sets": (replace(MARCH, textures=("emissive",), uv_sets=2), "in vec2 v_uv1;"),
    "vertex_colors": (replace(MARCH, vertex_colors=True), "surface.base *= v_color.rgb;"),
    "vertex_tangents": (
        replace(MARCH, textures=("normal",), uv_sets=1, vertex_tangents=True),
        "vec3 tangent = v_tangent.xyz",
    ),
    "alpha_mode": (replace(MARCH, alpha_mode="MASK"), "if (surface.alpha < u_alpha_cutoff) {"),
    "unlit": (replace(MARCH, unlit=True), "frag_color = vec4(srgb_encode(surface.base), surface.alpha);"),
}


def _compiled(features: RenderFeatures) -> list[str]:
    """The lines the compiler sees for ``features``, comments left out."""
    return [line for line in active_lines(compose("surface.frag", features)) if line and not line.startswith("//")]


def _code(features: RenderFeatures) -> list[str]:
    """The compiled lines without the feature flags' own #define lines."""
    flags = ("#define FEATURE_", "#define DEBUG_VIEW_", "#define MARCH_COUNTS_STEPS", "#define LIGHT_COUNT")
    return [line for line in _compiled(features) if not line.startswith(flags)]


def _has(lines: list[str], marker: str) -> bool:
    """Whether a line begins with ``marker`` (a trailing newline in it: is exactly ``marker``)."""
    return any(f"{line}\n" == marker if marker.endswith("\n") else line.startswith(marker) for line in lines)


@pytest.mark.parametrize("flag", list(FEATURE_MARKERS))
def test_a_features_code_is_compiled_only_when_its_key_asks(flag):
    features, marker = FEATURE_MARKERS[flag]
    assert _has(_compiled(features), marker), f"{flag}: its code is missing when asked for"
    assert not _has(_compiled(MARCH), marker), f"{flag}: its code is compiled into the bare march"
    for other, (other_features, _) in FEATURE_MARKERS.items():
        asked = getattr(other_features.canonical(), flag)
        if not asked or asked in ("extrusion", "bilinear", "OPAQUE"):  # keys that do not ask for it
            assert not _has(_compiled(other_features), marker), f"{flag}: compiled in when only {other} was asked"


def test_the_bare_march_compiles_no_optional_effect():
    lines = _compiled(MARCH)
    assert "bool inside = texel.a >= 0.5;" in lines  # the march itself is there
    assert not any("gl_FragDepth" in line or "FEATURE_REFINE" in line or "u_outward" in line for line in lines)
    assert not any(line.startswith("#extension") for line in lines)
    plain = _compiled(RenderFeatures())
    assert not any("march(" in line for line in plain), "a surface without a map compiles no march"


def test_canonical_keys_drop_what_cannot_matter():
    # Nothing to tile, grow, shadow, refine or write without a march: the plain surface's key.
    for flag in ("tiled", "outward", "shadows", "refine", "non_square", "depth_write"):
        assert replace(RenderFeatures(), **{flag: 1}).canonical() == RenderFeatures(), flag
    # The texel walk's hits sit on the walls already: refinement is for outward level sets only.
    assert replace(MARCH, refine=4).canonical() == MARCH
    with pytest.raises(ValueError, match="refinement steps"):
        replace(MARCH, outward=True, refine=17).canonical()
    # A debug view draws no lighting, so it marches no shadows.
    assert replace(MARCH, shadows=True, debug_view="normals").canonical().shadows is False
    with pytest.raises(ValueError, match="unknown debug view"):
        RenderFeatures(debug_view="wireframe").canonical()
    # Wall normals from the march's texel: only where the march reads the hit's texel (the inward
    # extrusion march) and a wall normal is drawn (the shading, the normals view).
    texel = replace(MARCH, wall_normals="texel")
    assert texel.canonical().wall_normals == "texel"
    assert replace(texel, debug_view="normals").canonical().wall_normals == "texel"
    for cannot in (
        replace(texel, extrusion=False),
        replace(texel, outward=True),
        replace(texel, technique="relief"),
        replace(texel, debug_view="iterations"),
        replace(texel, debug_view="depth"),
    ):
        assert cannot.canonical().wall_normals == "bilinear", cannot
    assert "vec2 g = textureLod(u_map_linear, hit.p.xy - floor(hit.p.xy), 0.0).rg * 2.0 - 1.0;" in _compiled(MARCH)
    assert not any(line.startswith("vec2 g = textureLod(u_map_linear") for line in _compiled(texel)), "read twice"
    with pytest.raises(ValueError, match="unknown wall normals"):
        replace(MARCH, wall_normals="smooth").canonical()


def test_the_light_count_is_compiled_in(gl):
    """The lights' loop is bounded by a define, which the compiler unrolls (bounded by a uniform,
    the loop doubled a plain surface's frame on llvmpipe); debug views shade nothing and share
    one program whatever the lights."""
    three = replace(MARCH, lights=3)
    assert "#define LIGHT_COUNT 3" in compose("surface.frag", three)
    assert "for (int i = 0; i < LIGHT_COUNT; ++i) {" in _compiled(three)  # the shading's loop
    shadows = _compiled(replace(three, shadows=True))
    assert shadows.count("for (int i = 0; i < LIGHT_COUNT; ++i) {") == 2  # and the shadows' one
    assert "#define LIGHT_COUNT 0" in compose("surface.frag", replace(three, debug_view="depth"))
    cache = ProgramCache(gl)
    assert cache.get(three) is not cache.get(MARCH)
    assert cache.get(replace(three, debug_view="normals")) is cache.get(replace(MARCH, debug_view="normals"))
    for bad in (-1, 9, 1.0, True):
        with pytest.raises(ValueError, match="light count"):
            replace(MARCH, lights=bad).canonical()


def test_different_keys_give_different_programs_and_equal_keys_one(gl):
    cache = ProgramCache(gl)
    keys = [MARCH, RenderFeatures()] + [features for features, _ in FEATURE_MARKERS.values()]
    programs = [cache.get(key) for key in keys]
    for (a, pa), (b, pb) in itertools.combinations(zip(keys, programs, strict=True), 2):
        assert pa is not pb, f"{a} and {b} share a program"
        # Different code, not just different flag lines: every key changes what is compiled.
        assert _code(a) != _code(b), f"{a} and {b} compile the same code"
    assert cache.get(RenderFeatures(tiled=True, refine=4)) is cache.get(RenderFeatures())
    assert cache.get(replace(MARCH, shadows=True, debug_view="uv")) is cache.get(replace(MARCH, debug_view="uv"))
    assert "u_map_nearest" in cache.get(MARCH) and "u_map_nearest" not in cache.get(RenderFeatures())
    outward = replace(MARCH, outward=True)
    assert cache.get(replace(outward, refine=4)) is not cache.get(replace(outward, refine=8))
    assert "#define FEATURE_REFINE 8" in compose("surface.frag", replace(outward, refine=8))


@pytest.mark.parametrize(
    ("marker", "users"),
    [
        ("for (int k = 0; k < BINARY_STEPS; ++k) {", {"relief", "relaxed-cone"}),
        ("float t = gap_prev - gap > 0.0 ? gap_prev / (gap_prev - gap) : 1.0;", {"pom"}),
        ("cone = max(cone - off_centre - HALF_DIAGONAL - u_distance_slack, 0.0);", {"cone", "relaxed-cone"}),
        ("float cone = textureLod(u_relaxed_cones, min(here.xy, sample_limit), 0.0).r;", {"relaxed-cone"}),
    ],
)
def test_each_technique_compiles_only_its_own_refinement(marker, users):
    for other in ("extrusion", "relief", "pom", "cone", "relaxed-cone"):
        assert _has(_compiled(replace(MARCH, technique=other)), marker) == (other in users), other
    for technique in users:
        # The height-field methods take none of extrusion mapping's extras.
        key = replace(MARCH, technique=technique, outward=True, refine=4, shadows=True, tiled=True).canonical()
        assert (key.outward, key.refine, key.shadows, key.tiled) == (False, 0, False, False)


def _shader_files() -> list:
    from importlib import resources

    root = resources.files("extrutool.shaders")
    return [
        entry
        for folder in (root, root / "bench")
        for entry in folder.iterdir()
        if entry.name.endswith((".glsl", ".frag", ".vert"))
    ]


def test_the_define_table_is_the_one_list_of_the_shaders_feature_macros():
    """Every macro a shader's #if tests is in features.DEFINES (or its codes, or the shared
    constants), or defined by the shaders themselves; and every entry of the table is used."""
    import re

    from extrutool.render.features import DEFINES, SHARED_DEFINES

    declared = {define.name for define in DEFINES} | set(SHARED_DEFINES)
    declared |= {code for define in DEFINES for code in define.codes}
    texts = {entry.name: entry.read_text(encoding="utf-8") for entry in _shader_files()}
    own = {name for text in texts.values() for name in re.findall(r"^\s*#define\s+(\w+)", text, re.M)}
    tested = set()
    for text in texts.values():
        for condition in re.findall(r"^\s*#(?:if|ifdef|ifndef|elif)\b(.*)$", text, re.M):
            tested |= set(re.findall(r"\b[A-Z][A-Z0-9_]+\b", condition))
    tested -= {name for name in tested if name.startswith("GL_")}
    assert tested - declared - own == set(), "macros the shaders test that the table does not declare"
    everything = "\n".join(texts.values())
    named = {define.name for define in DEFINES} | set(SHARED_DEFINES)  # codes may name a default no #if tests
    unused = {name for name in named if not re.search(rf"\b{name}\b", everything)}
    assert unused == set(), "table entries no shader uses"
