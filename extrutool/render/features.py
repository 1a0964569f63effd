"""What a program compiles in: the feature key, and the table of ``#define``s it turns into.

The table, :data:`DEFINES`, is the one list of the shaders' feature macros: ``shaders/*.frag``
and docs/rendering.md point here rather than repeat it, and tests/test_features.py checks that
every macro a shader tests is in it. Only structural choices become defines (the flags,
refinement's step count and the number of lights: loop bounds, which the compiler then
unrolls); numbers stay uniforms, so the number of programs stays small and a parameter change
never recompiles. Codes are macros, not consts: ``#if`` cannot see a ``const int``.

GL-free: the library and the CLI read these names without loading moderngl.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from extrutool.core.march import MAX_STEPS_LIMIT
from extrutool.gltf.constants import ALPHA_MODES, MAX_UV_SETS, TEXTURE_SLOTS

#: Debug views (``preview --debug``) and their shader codes.
DEBUG_VIEWS = {"iterations": 1, "normals": 2, "depth": 3, "uv": 4}

#: Directional lights a frame can have (the shader's loop bound).
MAX_LIGHTS = 8

#: Bisection steps that refine outward-extrusion hits (``preview --refine``): each halves the
#: interval between the last sample outside the level set and the first inside (at most a
#: quarter texel), so 4 steps leave 1/64 texel. Part of the feature key: the loop is unrolled.
DEFAULT_REFINE_STEPS = 4
MAX_REFINE_STEPS = 16

#: Marching techniques (``preview --technique``) and their shader codes: the paper's extrusion
#: mapping and the height-field methods it compares itself with.
TECHNIQUES = {"extrusion": 0, "relief": 1, "pom": 2, "cone": 3, "relaxed-cone": 4}

#: Where wall normals come from (``preview --wall-normals``): ``bilinear`` reads the stored
#: gradient again, filtered, at the hit (smooth along curved walls); ``texel`` takes it from the
#: texel the march met the wall in, which it has just read (the paper's section 4.2, one read
#: fewer per pixel, shading constant across each texel's stretch of wall).
WALL_NORMALS = ("bilinear", "texel")
DEFAULT_WALL_NORMALS = "bilinear"

#: Alpha modes' shader codes (OPAQUE compiles no alpha code at all).
ALPHA_CODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}

#: Constants every program is compiled with (loop bounds).
SHARED_DEFINES = {"MAX_STEPS_LIMIT": str(MAX_STEPS_LIMIT), "MAX_LIGHTS": str(MAX_LIGHTS)}


@dataclass(frozen=True)
class RenderFeatures:
    """What a primitive's material and the frame need compiled in. Use :meth:`canonical`."""

    extrusion: bool = False
    tiled: bool = False  # map repeats over the face and is not periodic: steps stop at copy edges
    debug_view: str | None = None  # one of DEBUG_VIEWS, drawn instead of the shading
    stats: bool = False  # a second output with iterations and hit depth per pixel
    depth_write: bool = False  # the hit's depth, for scenes where extrusions meet other surfaces
    outward: bool = False  # walls on a level set of the distance (paper 4.3), not the shape's edge
    shadows: bool = False  # walls shadowed by the extrusion itself, by a second march to each light
    refine: int = 0  # bisection steps on outward hits (a constant: see extrusion_march.glsl)
    non_square: bool = False  # W != H: steps scale x and y by their own texel counts
    double_sided: bool = False  # back faces drawn too, each with its own extrusion into the surface
    technique: str = "extrusion"  # one of TECHNIQUES: the paper's march, or a height-field method
    lights: int = 1  # directional lights shaded (a loop bound the compiler unrolls; 0 in debug views)
    wall_normals: str = DEFAULT_WALL_NORMALS  # one of WALL_NORMALS: the gradient read again, or the march's texel's
    floor: bool = False  # rays that meet no shape draw the floor at the extrusion depth (emboss, engrave)
    charts: bool = False  # the march stops at its chart's edge (a chart map of an unwrapped atlas)
    # The material: only what it uses is compiled in (its numbers are uniforms).
    textures: tuple[str, ...] = ()  # texture slots read, in TEXTURE_SLOTS order
    uv_sets: int = 0  # UV sets passed to the textures (1 + the highest texCoord they use)
    vertex_colors: bool = False  # COLOR_0 multiplies the base colour
    vertex_tangents: bool = False  # the normal map's frame from TANGENT, not from screen derivatives
    alpha_mode: str = "OPAQUE"  # one of ALPHA_MODES
    unlit: bool = False  # KHR_materials_unlit: the base colour as it is

    def canonical(self) -> RenderFeatures:
        """Drop flags that cannot matter, so equivalent requests share one program."""
        unknown = set(self.textures) - set(TEXTURE_SLOTS)
        if unknown:
            raise ValueError(
                f"unknown texture slot(s) {', '.join(sorted(unknown))}; choose from {', '.join(TEXTURE_SLOTS)}"
            )
        if self.alpha_mode not in ALPHA_MODES:
            raise ValueError(f"unknown alpha mode {self.alpha_mode!r}; choose one of {', '.join(ALPHA_MODES)}")
        if isinstance(self.uv_sets, bool) or not isinstance(self.uv_sets, int) or not 0 <= self.uv_sets <= MAX_UV_SETS:
            raise ValueError(f"uv_sets must be an integer from 0 to {MAX_UV_SETS}, got {self.uv_sets!r}")
        ordered = tuple(slot for slot in TEXTURE_SLOTS if slot in self.textures)
        if ordered != self.textures:
            return replace(self, textures=ordered).canonical()
        if not self.textures and self.uv_sets:
            return replace(self, uv_sets=0).canonical()
        if self.vertex_tangents and "normal" not in self.textures:
            return replace(self, vertex_tangents=False).canonical()
        if self.debug_view is not None:
            # Debug views show geometry and the march, not the colours: of the material they keep
            # the normal map (the normals view shows it) and MASK's cut-outs (which change what
            # is drawn, so they read the base colour's alpha); BLEND is drawn opaque.
            mask = self.alpha_mode == "MASK"
            kept = tuple(
                slot
                for slot in self.textures
                if (slot == "normal" and self.debug_view == "normals") or (slot == "base_color" and mask)
            )
            wanted = replace(
                self,
                textures=kept,
                vertex_colors=self.vertex_colors and mask,
                alpha_mode="MASK" if mask else "OPAQUE",
                unlit=False,
            )
            if wanted != self:
                return wanted.canonical()
        unlit_reads = ("base_color",)  # KHR_materials_unlit: the base colour (and its alpha) alone
        if self.unlit and (self.lights or self.shadows or any(slot not in unlit_reads for slot in self.textures)):
            # Unlit: no light reaches the shading, so nothing that only lighting reads is compiled.
            kept = tuple(slot for slot in self.textures if slot in unlit_reads)
            return replace(self, lights=0, shadows=False, textures=kept, vertex_tangents=False).canonical()
        if self.debug_view is not None and self.debug_view not in DEBUG_VIEWS:
            raise ValueError(f"unknown debug view {self.debug_view!r}; choose one of {', '.join(DEBUG_VIEWS)}")
        if (
            isinstance(self.refine, bool)
            or not isinstance(self.refine, int)
            or not 0 <= self.refine <= MAX_REFINE_STEPS
        ):
            raise ValueError(f"refinement steps must be an integer from 0 to {MAX_REFINE_STEPS}, got {self.refine!r}")
        if isinstance(self.lights, bool) or not isinstance(self.lights, int) or not 0 <= self.lights <= MAX_LIGHTS:
            raise ValueError(f"the light count must be an integer from 0 to {MAX_LIGHTS}, got {self.lights!r}")
        if self.debug_view is not None and self.lights:
            # A debug view draws no lighting: it shares one program whatever the lights.
            return replace(self, lights=0).canonical()
        if self.technique not in TECHNIQUES:
            raise ValueError(f"unknown technique {self.technique!r}; choose one of {', '.join(TECHNIQUES)}")
        if self.wall_normals not in WALL_NORMALS:
            raise ValueError(f"unknown wall normals {self.wall_normals!r}; choose one of {', '.join(WALL_NORMALS)}")
        if self.debug_view not in (None, "normals") and self.wall_normals != DEFAULT_WALL_NORMALS:
            # Only the shading and the normals view show a wall normal.
            return replace(self, wall_normals=DEFAULT_WALL_NORMALS).canonical()
        if not self.extrusion:
            return replace(
                self,
                tiled=False,
                depth_write=False,
                outward=False,
                shadows=False,
                refine=0,
                non_square=False,
                technique="extrusion",
                wall_normals=DEFAULT_WALL_NORMALS,
                floor=False,
                charts=False,
            )
        key = self
        if key.technique != "extrusion":
            # The height-field methods draw the shape's plain outline and shadow nothing: outward
            # extrusion, its refinement, self-shadowing and per-copy limits are extrusion mapping's.
            # Their normals are read at the hit, as a normal map is.
            key = replace(
                key,
                outward=False,
                refine=0,
                shadows=False,
                tiled=False,
                wall_normals=DEFAULT_WALL_NORMALS,
                floor=False,
                charts=False,
            )
        # A debug view draws no lighting, so a shadow march would be wasted work; the iterations
        # view counts the march alone, so refining its hits would change nothing it shows.
        if key.debug_view is not None:
            key = replace(key, shadows=False)
        if key.debug_view == "iterations":
            key = replace(key, refine=0)
        # The texel walk lands its first sample inside the shape within a hundredth of a texel of
        # the wall (it steps to texel edges near walls), so bisection has nothing to refine there;
        # outward level sets are crossed in quarter-texel steps and need it.
        if not key.outward:
            key = replace(key, refine=0)
        # The outward march reads the distance alone, from four texels around the level set: no
        # texel of its holds the hit's gradient, so its walls read it again in any case.
        if key.outward:
            key = replace(key, wall_normals=DEFAULT_WALL_NORMALS)
        return key

    def defines(self) -> dict[str, str]:
        """The ``#define`` lines this key compiles with (besides :data:`SHARED_DEFINES`)."""
        key = self.canonical()
        defines: dict[str, str] = {}
        for define in DEFINES:
            value = define.value(key)
            if value is not None:
                defines.update(define.codes)
                defines[define.name] = value
        return defines


def _flag(on: bool) -> str | None:
    return "1" if on else None


def _codes(prefix: str, table: dict[str, int]) -> dict[str, str]:
    return {f"{prefix}{name.upper().replace('-', '_')}": str(code) for name, code in table.items()}


@dataclass(frozen=True)
class Define:
    """One feature macro: its name, what its code does, and its value for a canonical key (None:
    not defined). ``codes`` are the named values its value is compared with (``#if X == CODE``),
    defined alongside it."""

    name: str
    meaning: str
    value: Callable[[RenderFeatures], str | None]
    codes: dict[str, str] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "codes", self.codes or {})


#: Every feature macro the shaders test, in one table.
DEFINES: tuple[Define, ...] = (
    Define("FEATURE_EXTRUSION", "the extrusion march: the material has a map", lambda k: _flag(k.extrusion)),
    Define(
        "FEATURE_TILED",
        "the map repeats over the face and is not periodic: steps stop at copy edges",
        lambda k: _flag(k.tiled),
    ),
    Define(
        "FEATURE_STATS",
        "a second output with the march's iterations and hit depth per pixel",
        lambda k: _flag(k.stats),
    ),
    Define(
        "FEATURE_DEPTH_WRITE",
        "the hit's depth, so extrusions meet other surfaces where real geometry would",
        lambda k: _flag(k.depth_write),
    ),
    Define("FEATURE_OUTWARD", "walls on a level set of the distance (paper 4.3)", lambda k: _flag(k.outward)),
    Define(
        "FEATURE_SHADOWS",
        "walls shadowed by the extrusion itself: a second march to each light",
        lambda k: _flag(k.shadows),
    ),
    Define(
        "FEATURE_NON_SQUARE", "W != H: steps scale x and y by their own texel counts", lambda k: _flag(k.non_square)
    ),
    Define(
        "FEATURE_DOUBLE_SIDED",
        "back faces drawn too, each with its own extrusion into the surface",
        lambda k: _flag(k.double_sided),
    ),
    Define(
        "FEATURE_TEXEL_NORMALS",
        "wall normals from the texel the march met the wall in, not read again filtered",
        lambda k: _flag(k.wall_normals == "texel"),
    ),
    Define(
        "FEATURE_REFINE",
        "bisection steps on outward hits (an unrolled loop bound)",
        lambda k: str(k.refine) if k.refine else None,
    ),
    Define(
        "LIGHT_COUNT", "directional lights shaded (an unrolled loop bound; 0 in debug views)", lambda k: str(k.lights)
    ),
    Define(
        "FEATURE_TECHNIQUE",
        "a height-field technique's march instead of extrusion mapping's (one of the TECHNIQUE_* codes)",
        lambda k: str(TECHNIQUES[k.technique]) if k.technique != "extrusion" else None,
        _codes("TECHNIQUE_", TECHNIQUES),
    ),
    Define(
        "FEATURE_DEBUG_VIEW",
        "a debug view drawn instead of the shading (one of the DEBUG_VIEW_* codes)",
        lambda k: str(DEBUG_VIEWS[k.debug_view]) if k.debug_view is not None else None,
        _codes("DEBUG_VIEW_", DEBUG_VIEWS),
    ),
    Define(
        "FEATURE_FLOOR",
        "rays that meet no shape draw the floor at the extrusion depth, and the domain's rim (emboss, engrave)",
        lambda k: _flag(k.floor),
    ),
    Define(
        "FEATURE_CHARTS",
        "the march reads the chart map and stops at its chart's edge (unwrapped atlases)",
        lambda k: _flag(k.charts),
    ),
    *(
        Define(
            f"FEATURE_{slot.upper()}_TEXTURE",
            f"the material's {slot.replace('_', '-')} texture is read",
            lambda k, slot=slot: _flag(slot in k.textures),
        )
        for slot in TEXTURE_SLOTS
    ),
    Define("UV_SETS", "UV sets passed to the material's textures (TEXCOORD_0 up)", lambda k: str(k.uv_sets)),
    Define("FEATURE_VERTEX_COLORS", "COLOR_0 multiplies the base colour", lambda k: _flag(k.vertex_colors)),
    Define(
        "FEATURE_VERTEX_TANGENTS",
        "the normal map's frame from the TANGENT attribute, not from screen derivatives",
        lambda k: _flag(k.vertex_tangents),
    ),
    Define(
        "FEATURE_ALPHA",
        "the material's alpha mode (one of the ALPHA_* codes; opaque materials leave it undefined)",
        lambda k: str(ALPHA_CODES[k.alpha_mode]) if k.alpha_mode != "OPAQUE" else None,
        _codes("ALPHA_", ALPHA_CODES),
    ),
    Define("FEATURE_UNLIT", "KHR_materials_unlit: the base colour, no lighting", lambda k: _flag(k.unlit)),
    Define(
        "MARCH_COUNTS_STEPS",
        "the march counts its iterations (for the stats output or the iterations view)",
        lambda k: _flag(k.extrusion and (k.stats or k.debug_view == "iterations")),
    ),
)
