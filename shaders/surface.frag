#version 330 core
// Fragment stage for every surface. Feature defines, injected after #version, select what is
// compiled; the one list of them, with what each one's code does, is DEFINES in
// extrutool/render/features.py (tests/test_features.py checks that every macro tested here is in it).

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
#ifdef FEATURE_EXTRUSION
in vec3 v_map_dx;   // the rows of world-to-map, from the vertex stage (see surface.vert):
                    // world-space gradients of map x, y and z
in vec3 v_map_dy;
in vec3 v_map_dz;
in float v_has_frame;
#endif

uniform vec3 u_eye;

#ifdef FEATURE_DEPTH_WRITE
// The hit lies behind the polygon, never in front: say so (GL_ARB_conservative_depth, enabled by
// the composer right after #version), and early depth tests still work.
#ifdef GL_ARB_conservative_depth
layout(depth_greater) out float gl_FragDepth;
#endif
uniform mat4 u_view_projection;
#endif

layout(location = 0) out vec4 frag_color;
#ifdef FEATURE_STATS
// x: view-march iterations, y: hit depth (0 top, 1 floor), z: shadow-march iterations
layout(location = 1) out vec4 frag_stats;
#endif

#include "lighting.glsl"
#ifdef FEATURE_DEBUG_VIEW
#include "debug_views.glsl"
#endif

#ifdef FEATURE_EXTRUSION
#include "extrusion_march.glsl"
#ifdef FEATURE_TECHNIQUE
#include "heightfield_march.glsl"
#endif

uniform vec2 u_tiles;            // map repetitions over the unit UV square
#endif

#ifdef FEATURE_SHADOWS
// Self-shadowing: from just outside a wall hit, the same march towards each light; a ray that
// meets the shape before leaving through the top (z = 0) or the domain's sides is blocked.
// Top faces are never shadowed: nothing lies above them.
float shadowed_lambert(vec3 normal, MarchHit hit, mat3 world_to_map, vec2 domain_lo, inout int shadow_steps) {
    float lambert = 0.0;
    vec3 start = hit.outside;  // the view ray's last sample outside the shape, just before the wall
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        float l = lambert_of(normal, i);
        vec3 to_light = world_to_map * u_light_directions[i];
        if (l > 0.0 && to_light.z < 0.0) {
            MarchHit blocker = march(start, to_light, domain_lo, domain_lo + u_tiles, false);
            shadow_steps += blocker.steps;
            l = blocker.found ? 0.0 : l;  // behind another wall
        } else {
            l = 0.0;  // facing away, or below the surface's horizon
        }
        lambert += l;
    }
    return lambert;
}
#endif

void main() {
    vec3 normal = normalize(v_normal);
#ifdef FEATURE_DOUBLE_SIDED
    // Seen from behind, the surface faces the other way, and its extrusion goes in from that side.
    normal = gl_FrontFacing ? normal : -normal;
#endif
#ifdef FEATURE_SHADOWS
    float lambert = -1.0;  // < 0: not computed, shade as usual
#endif
    int steps = 0;          // view-march iterations (0 without a march)
    int shadow_steps = 0;   // shadow-march iterations, all lights together
    float hit_depth = 0.0;  // 0 on the polygon, 1 at the extrusion depth
    vec2 hit_uv = v_uv;     // where the ray met the extrusion, in UV
    bool missed = false;    // a ray that met nothing, drawn only by the iterations view
#ifdef FEATURE_DEPTH_WRITE
    gl_FragDepth = gl_FragCoord.z;  // every path writes it: the polygon's own depth by default
#endif
#ifdef FEATURE_EXTRUSION
    if (v_has_frame > 0.5) {
        // The fragment's own view ray, P - eye (linear in world space, so its interpolation is
        // exact), taken into map space by the interpolated rows. Where a vertex has no frame the
        // rows are the others' blend times the frame weight (1 where all three have one), so the
        // weight is divided out: the ray is then P - eye's image under that blend, and a hit at
        // s times the ray lies s times P - eye from P (the depth write).
        vec3 eye_to_fragment = v_world - u_eye;
        vec3 map_dz = v_map_dz;
#ifdef FEATURE_DOUBLE_SIDED
        // From behind, z runs the other way: the frame's third column, and with it the third row
        // of its inverse, changes sign.
        if (!gl_FrontFacing) {
            map_dz = -map_dz;
        }
#endif
        vec3 ray = vec3(dot(v_map_dx, eye_to_fragment), dot(v_map_dy, eye_to_fragment), dot(map_dz, eye_to_fragment))
                   / v_has_frame;
        vec2 domain_lo = floor(v_uv) * u_tiles;  // the UV unit square holding this fragment
#ifdef FEATURE_TECHNIQUE
        MarchHit hit = heightfield_march(vec3(v_uv * u_tiles, 0.0), ray, domain_lo, domain_lo + u_tiles);
#else
        MarchHit hit = march(vec3(v_uv * u_tiles, 0.0), ray, domain_lo, domain_lo + u_tiles, true);
#endif
        if (!hit.found) {
#if defined(FEATURE_DEBUG_VIEW)
#if FEATURE_DEBUG_VIEW == DEBUG_VIEW_ITERATIONS
            missed = true;  // the iterations view shows what misses cost too, half transparent
#else
            discard;
#endif
#else
            discard;
#endif
        }
        steps = hit.steps;
        hit_depth = hit.p.z;
        hit_uv = hit.p.xy / u_tiles;
#ifdef FEATURE_DEPTH_WRITE
        // The hit lies on the view ray, s times P - eye from P, where s is its z (depth from the
        // polygon) over the ray's.
        float along = ray.z > 0.0 ? hit.p.z / ray.z : 0.0;
        vec3 world_hit = v_world + along * eye_to_fragment;
        vec4 clip = u_view_projection * vec4(world_hit, 1.0);
        gl_FragDepth = clamp(0.5 * clip.z / clip.w + 0.5, gl_FragCoord.z, 1.0);
#endif
        if (!hit.top) {
            // The stored gradient is a unit vector in texel space: as a covector in map space
            // it is (W gx, H gy, 0), and covectors go to world space through the rows of
            // world-to-map (v_map_dx, v_map_dy: the gradients of map x and y). It is read
            // within the map copy the hit lies in: a map that does not repeat clamps at its
            // edges, and its UVs may sit in any unit square.
#ifdef FEATURE_TEXEL_NORMALS
            // From the texel the march met the wall in (paper 4.2): one read fewer per pixel
            // (llvmpipe pays for the filtered read on every pixel, top faces too), at the price
            // of shading constant across each texel's stretch of wall.
            vec2 g = hit.gradient * 2.0 - 1.0;
#else
            vec2 g = textureLod(u_map_linear, hit.p.xy - floor(hit.p.xy), 0.0).rg * 2.0 - 1.0;
#endif
            vec3 wall = g.x * u_map_size.x * v_map_dx + g.y * u_map_size.y * v_map_dy;
            normal = length(wall) > 0.0 ? normalize(wall) : normal;
#ifdef FEATURE_SHADOWS
            mat3 world_to_map = transpose(mat3(v_map_dx, v_map_dy, map_dz));
            lambert = shadowed_lambert(normal, hit, world_to_map, domain_lo, shadow_steps);
#endif
        }
    }
    // Degenerate UVs (no frame): the plain surface, never a division by zero.
#endif
#if !defined(FEATURE_DEBUG_VIEW) && defined(FEATURE_SHADOWS)
    frag_color = vec4(lambert >= 0.0 ? shade_lambert(lambert) : shade(normal), 1.0);
#elif !defined(FEATURE_DEBUG_VIEW)
    frag_color = vec4(shade(normal), 1.0);
#elif FEATURE_DEBUG_VIEW == DEBUG_VIEW_ITERATIONS
#ifdef FEATURE_EXTRUSION
    float budget = float(max(u_max_steps, 1));
#else
    float budget = 1.0;
#endif
    frag_color = vec4(heat(float(steps) / budget), missed ? 0.5 : 1.0);
#elif FEATURE_DEBUG_VIEW == DEBUG_VIEW_NORMALS
    frag_color = vec4(normal * 0.5 + 0.5, 1.0);
#elif FEATURE_DEBUG_VIEW == DEBUG_VIEW_DEPTH
    frag_color = vec4(vec3(hit_depth), 1.0);
#elif FEATURE_DEBUG_VIEW == DEBUG_VIEW_UV
    frag_color = vec4(fract(hit_uv), 0.0, 1.0);
#else
#error unknown FEATURE_DEBUG_VIEW code
#endif
#ifdef FEATURE_STATS
    frag_stats = vec4(float(steps), hit_depth, float(shadow_steps), 1.0);
#endif
}
