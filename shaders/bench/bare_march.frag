#version 330 core
// The bare march, for benchmarks only (extrutool bench effects): the smallest program that draws
// what surface.frag draws for a scene that enables no effect (the march, the wall normal, one
// light), written straight, with none of surface.frag's conditional code or light loop; only the
// degenerate-frame guard, without which the march is undefined.
// A no-effect scene should cost no more than this: that is what compiling effects out is for.

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_map_dx;  // the rows of world-to-map (surface.vert)
in vec3 v_map_dy;
in vec3 v_map_dz;
in float v_has_frame;

uniform vec3 u_eye;

layout(location = 0) out vec4 frag_color;

#include "brdf.glsl"
uniform vec4 u_base_color;
uniform float u_metallic;
uniform float u_roughness;
uniform vec3 u_emissive;
#include "extrusion_march.glsl"

void main() {
    vec3 normal = normalize(v_normal);
    // Every light visible, set first as surface.frag sets it: set after the march's branch, the
    // same image took 3-8% longer on llvmpipe (1024x768, four paired runs, 2026-12).
    float visible[MAX_LIGHTS];
    for (int i = 0; i < MAX_LIGHTS; ++i) {
        visible[i] = 1.0;
    }
    // The march needs a frame: without this guard degenerate UVs give NaN (the one check kept).
    if (v_has_frame > 0.5) {
        vec2 domain_lo = floor(v_uv) * u_tiles;
        vec3 eye_to_fragment = v_world - u_eye;
        vec3 ray = vec3(dot(v_map_dx, eye_to_fragment), dot(v_map_dy, eye_to_fragment), dot(v_map_dz, eye_to_fragment))
                   / v_has_frame;
        MarchHit hit = march(vec3(v_uv * u_tiles, 0.0), ray, domain_lo, domain_lo + u_tiles, true);
        if (!hit.found) {
            discard;
        }
        if (!hit.top) {
            vec2 g = textureLod(u_map_linear, hit.p.xy - floor(hit.p.xy), 0.0).rg * 2.0 - 1.0;
            vec3 wall = g.x * u_map_size.x * v_map_dx + g.y * u_map_size.y * v_map_dy;
            normal = length(wall) > 0.0 ? normalize(wall) : normal;
        }
    }
    // One light and the factors alone: what surface.frag shades a texture-less material with.
    Surface surface = Surface(u_base_color.rgb, 1.0, u_metallic, u_roughness, 1.0, u_emissive);
    frag_color = vec4(srgb_encode(shade(surface, normal, normalize(u_eye - v_world), visible)), 1.0);
}
