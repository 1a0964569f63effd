#version 330 core
// The least any technique in extrutool bench render does, for benchmarks only: the plane drawn,
// the map read once per pixel at the point the view ray enters it, and that pixel lit with one
// light or discarded. Every technique reads at least this texel (it tells whether the ray meets
// the shape's top), so no march, however cheap, gives a frame shorter than this one; a technique
// whose frame is under three of these can be beaten threefold by none. It draws no walls: only
// its time is of use.

in vec3 v_normal;
in vec2 v_uv;

uniform vec2 u_tiles;

layout(location = 0) out vec4 frag_color;

#include "lighting.glsl"
#include "extrusion_march.glsl"

void main() {
    vec2 p = v_uv * u_tiles;
    vec2 domain_hi = (floor(v_uv) + 1.0) * u_tiles;
    if (map_at(p, domain_hi - 0.5 / u_map_size).a < 0.5) {
        discard;
    }
    frag_color = vec4(shade_lambert(lambert_of(normalize(v_normal), 0)), 1.0);
}
