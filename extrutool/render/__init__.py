"""The renderer: the only package that touches OpenGL (moderngl); this module itself does not,
so the library can name the debug views without loading GL."""

#: Debug views (``preview --debug``) and their shader codes. Codes are macros, not consts:
#: ``#if`` cannot see a ``const int``.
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
