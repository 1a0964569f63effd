#version 330 core
// The bare march, for benchmarks only (extrutool bench effects): the smallest program that draws
// what surface.frag draws for a scene that enables no effect (the march, the wall normal, one
// light), written straight, with none of surface.frag's conditional code or light loop; only the
// degenerate-frame guard, without which the march is undefined.
// A no-effect scene should cost no more than this: that is what compiling effects out is for.

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_dpdu;
in vec3 v_dpdv;

uniform vec3 u_eye;
uniform float u_depth;
uniform vec2 u_tiles;

layout(location = 0) out vec4 frag_color;

#include "lighting.glsl"
#include "extrusion_march.glsl"

void main() {
    vec3 normal = normalize(v_normal);
    mat3 frame = mat3(v_dpdu / u_tiles.x, v_dpdv / u_tiles.y, -normal * u_depth);
    // The march needs a frame: without this guard degenerate UVs give NaN (the one check kept).
    float det = determinant(frame);
    if (det * det > 1e-12 * dot(frame[0], frame[0]) * dot(frame[1], frame[1]) * dot(frame[2], frame[2])) {
        mat3 world_to_map = inverse(frame);
        vec2 domain_lo = floor(v_uv) * u_tiles;
        vec3 ray = world_to_map * (v_world - u_eye);
        MarchHit hit = march(vec3(v_uv * u_tiles, 0.0), ray, domain_lo, domain_lo + u_tiles, true);
        if (!hit.found) {
            discard;
        }
        if (!hit.top) {
            vec2 g = textureLod(u_map_linear, hit.p.xy - floor(hit.p.xy), 0.0).rg * 2.0 - 1.0;
            vec3 wall = transpose(world_to_map) * vec3(g * u_map_size, 0.0);
            normal = length(wall) > 0.0 ? normalize(wall) : normal;
        }
    }
    frag_color = vec4(shade_lambert(lambert_of(normal, 0)), 1.0);
}
