#version 330 core
// Fragment stage for every surface. Feature defines (injected after #version) select what is
// compiled: FEATURE_EXTRUSION (the march), FEATURE_TILED (repeated, non-periodic map).

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_dpdu;
in vec3 v_dpdv;

uniform vec3 u_eye;

out vec4 frag_color;

#include "lighting.glsl"

#ifdef FEATURE_EXTRUSION
#include "extrusion_march.glsl"

uniform sampler2D u_map_linear;  // the same map, bilinear: the gradient for wall normals
uniform float u_depth;           // extrusion depth in scene units
uniform vec2 u_tiles;            // map repetitions over the unit UV square
#endif

void main() {
    vec3 normal = normalize(v_normal);
#ifdef FEATURE_EXTRUSION
    // Columns: world displacement per map unit along x and y, and per unit of z (the depth,
    // into the surface). Inverting it takes the view ray into map space exactly, with the
    // face's real world-per-UV scale.
    mat3 frame = mat3(v_dpdu / u_tiles.x, v_dpdv / u_tiles.y, -normal * u_depth);
    float scale = length(frame[0]) * length(frame[1]) * length(frame[2]);
    if (abs(determinant(frame)) > 1e-6 * scale) {
        mat3 world_to_map = inverse(frame);
        vec3 ray = world_to_map * (v_world - u_eye);
        vec2 domain_lo = floor(v_uv) * u_tiles;  // the UV unit square holding this fragment
        MarchHit hit = march(v_uv * u_tiles, ray, domain_lo, domain_lo + u_tiles);
        if (!hit.found) {
            discard;
        }
        if (!hit.top) {
            // The stored gradient is a unit vector in texel space: as a covector in map space
            // it is (W gx, H gy, 0), and covectors go to world space by the transpose.
            vec2 g = textureLod(u_map_linear, hit.p.xy, 0.0).rg * 2.0 - 1.0;
            vec3 wall = transpose(world_to_map) * vec3(g * u_map_size, 0.0);
            normal = length(wall) > 0.0 ? normalize(wall) : normal;
        }
    }
    // Degenerate UVs (no frame): the plain surface, never a division by zero.
#endif
    frag_color = vec4(shade(normal), 1.0);
}
