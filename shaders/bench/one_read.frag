#version 330 core
// The least any technique in extrutool bench render does, for benchmarks only: the plane drawn,
// the map read once per pixel at the point the view ray enters it, and that pixel lit with one
// light or discarded. Extrusion mapping's march (inward) and the height-field methods all read
// this texel first, with the same call (it tells whether the ray meets the shape's top), so no
// march of theirs, however cheap, gives a frame shorter than this one. It draws no walls: only
// its time is of use. Outward extrusion reads its level set from four other texels: not bounded.

#ifdef FEATURE_OUTWARD
#error one_read.frag bounds the inward march and the height-field methods only
#endif

in vec3 v_normal;
in vec2 v_uv;

uniform vec2 u_tiles;

layout(location = 0) out vec4 frag_color;

#include "lighting.glsl"
#include "extrusion_march.glsl"

void main() {
    // The same domain and clamp as surface.frag's call to the march.
    vec2 domain_lo = floor(v_uv) * u_tiles;
    vec2 sample_limit = domain_lo + u_tiles - 0.5 / u_map_size;
    if (map_at(v_uv * u_tiles, sample_limit).a < 0.5) {
        discard;
    }
    frag_color = vec4(shade_lambert(lambert_of(normalize(v_normal), 0)), 1.0);
}
