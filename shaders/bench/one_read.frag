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

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;

uniform vec3 u_eye;

layout(location = 0) out vec4 frag_color;

#include "brdf.glsl"
uniform vec4 u_base_color;
uniform float u_metallic;
uniform float u_roughness;
uniform vec3 u_emissive;
#include "extrusion_march.glsl"

void main() {
    // Every light visible, set first as surface.frag sets it: set after the discard, the same
    // frame took 5% longer on llvmpipe (1024x768, two paired runs, 2026-12).
    float visible[MAX_LIGHTS];
    for (int i = 0; i < MAX_LIGHTS; ++i) {
        visible[i] = 1.0;
    }
    // The same domain and clamp as surface.frag's call to the march.
    vec2 domain_lo = floor(v_uv) * u_tiles;
    vec2 sample_limit = domain_lo + u_tiles - 0.5 / u_map_size;
    if (map_at(v_uv * u_tiles, sample_limit).a < 0.5) {
        discard;
    }
    // One light and the factors alone: what surface.frag shades a texture-less material with.
    Surface surface = Surface(u_base_color.rgb, 1.0, u_metallic, u_roughness, 1.0, u_emissive);
    frag_color = vec4(srgb_encode(shade(surface, normalize(v_normal), normalize(u_eye - v_world), visible)), 1.0);
}
