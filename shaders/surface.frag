#version 330 core
// Fragment stage for every surface. Feature defines, injected after #version, select what is
// compiled; the one list of them, with what each one's code does, is DEFINES in
// extrutool/render/features.py (tests/test_features.py checks that every macro tested here is in it).
//
// A fragment first finds the point it shows: the polygon's own, or with an extrusion the point
// the march meets (a top face, a wall, the floor or its rim); then reads the material there
// (material.glsl) and shades it with the glTF BRDF (brdf.glsl), written out sRGB-encoded.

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
const float BEYOND_FAR_PLANE = 0.99999994;  // the largest float below 1: still in front of the cleared depth
#endif

layout(location = 0) out vec4 frag_color;
#ifdef FEATURE_STATS
// x: view-march iterations, y: hit depth (0 top, 1 floor), z: shadow-march iterations
layout(location = 1) out vec4 frag_stats;
#endif

#include "brdf.glsl"
#include "material.glsl"
#ifdef FEATURE_DEBUG_VIEW
#include "debug_views.glsl"
#endif

#ifdef FEATURE_EXTRUSION
#include "extrusion_march.glsl"
#ifdef FEATURE_TECHNIQUE
#include "heightfield_march.glsl"
#endif
#endif

#ifdef FEATURE_SHADOWS
// How far a shadow ray from a wall is taken along before the march starts: until it is this many
// texels out from the wall (along the wall's normal), or at most SHADOW_SKIP_MAX_TEXELS of travel
// across the map. The march's shape is the nearest-sampled staircase of texels: from right at a
// slanted wall, a ray to the light meets the next step of the same wall a fraction of a texel on
// (lit walls drawn in stripes, one per step). The same ray, started a little further on, still
// meets every other wall in its way.
const float SHADOW_CLEAR_TEXELS = 1.0;
const float SHADOW_SKIP_MAX_TEXELS = 2.0;

// Self-shadowing: from just outside a wall hit (or just above the floor), the same march towards
// each light; a ray that meets the shape (or, with a floor, the rim) before leaving through the
// top (z = 0) is blocked. Top faces are never shadowed: nothing lies above them.
// wall_gradient: the wall's outward normal in texels (a unit vector; zero for the floor, whose
// rays start just above it).
void shadow_visibility(vec3 normal, vec3 start, vec2 wall_gradient, mat3 world_to_map, vec2 domain_lo,
                       inout int shadow_steps, inout float visible[MAX_LIGHTS]) {
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        vec3 to_light = world_to_map * u_light_directions[i];
        if (dot(normal, u_light_directions[i]) > 0.0 && to_light.z < 0.0) {
            vec2 across = to_light.xy * TEXELS_PER_UNIT;  // texels per unit of the ray parameter
            float away = dot(across, wall_gradient);
            float skip = dot(wall_gradient, wall_gradient) > 0.0
                ? min(SHADOW_CLEAR_TEXELS / max(away, 1e-6), SHADOW_SKIP_MAX_TEXELS / max(length(across), 1e-20))
                : 0.0;
            if (skip >= start.z / -to_light.z) {
                visible[i] = 1.0;  // out through the top before clear of its own wall's steps
                continue;
            }
            MarchHit blocker = march(start + skip * to_light, to_light, domain_lo, domain_lo + u_tiles, false);
            shadow_steps += blocker.steps;
            visible[i] = blocker.found ? 0.0 : 1.0;  // behind another wall
        } else {
            visible[i] = 0.0;  // facing away, or below the surface's horizon
        }
    }
}
#endif

void main() {
    vec3 normal = normalize(v_normal);
    bool back = false;
#ifdef FEATURE_DOUBLE_SIDED
    // Seen from behind, the surface faces the other way, and its extrusion goes in from that side.
    back = !gl_FrontFacing;
    normal = back ? -normal : normal;
#endif
    MaterialCoords coords = material_coords(v_world, v_uv);  // derivatives: before any branch
    float visible[MAX_LIGHTS];
    for (int i = 0; i < MAX_LIGHTS; ++i) {
        visible[i] = 1.0;
    }
    int steps = 0;          // view-march iterations (0 without a march)
    int shadow_steps = 0;   // shadow-march iterations, all lights together
    float hit_depth = 0.0;  // 0 on the polygon, 1 at the extrusion depth
    vec2 hit_uv = v_uv;     // where the ray met the extrusion, in UV
    bool missed = false;    // a ray that met nothing, drawn only by the iterations view
    bool mapped = true;     // the material's normal map applies: not on walls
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
        if (back) {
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
#ifdef FEATURE_SHADOWS
        vec2 shadow_gradient = vec2(0.0);  // the wall's normal in texels; none on the floor
#endif
        hit_uv = hit.p.xy / u_tiles;
#ifdef FEATURE_DEPTH_WRITE
        // The hit lies on the view ray, s times P - eye from P, where s is its z (depth from the
        // polygon) over the ray's.
        float along = ray.z > 0.0 ? hit.p.z / ray.z : 0.0;
        vec3 world_hit = v_world + along * eye_to_fragment;
        vec4 clip = u_view_projection * vec4(world_hit, 1.0);
        // Never in front of the polygon; a hit past the far plane (a ray marched far along a
        // UV layout that is not an atlas) is drawn at the far plane, not dropped by the depth test
        // against the cleared buffer (1.0).
        gl_FragDepth = max(min(0.5 * clip.z / clip.w + 0.5, BEYOND_FAR_PLANE), gl_FragCoord.z);
#endif
        if (!hit.top && !hit.on_floor) {
            // The stored gradient is a unit vector in texel space: as a covector in map space
            // it is (W gx, H gy, 0), and covectors go to world space through the rows of
            // world-to-map (v_map_dx, v_map_dy: the gradients of map x and y). It is read
            // within the map copy the hit lies in: a map that does not repeat clamps at its
            // edges, and its UVs may sit in any unit square. A rim's normal is its own.
#ifdef FEATURE_TEXEL_NORMALS
            // From the texel the march met the wall in (paper 4.2): one read fewer per pixel
            // (llvmpipe pays for the filtered read on every pixel, top faces too), at the price
            // of shading constant across each texel's stretch of wall.
            vec2 g = hit.gradient * 2.0 - 1.0;
#else
            vec2 g = textureLod(u_map_linear, hit.p.xy - floor(hit.p.xy), 0.0).rg * 2.0 - 1.0;
#endif
            g = hit.on_rim ? hit.rim_gradient : g;
            vec3 wall = g.x * u_map_size.x * v_map_dx + g.y * u_map_size.y * v_map_dy;
            normal = length(wall) > 0.0 ? normalize(wall) : normal;
            mapped = false;
#ifdef FEATURE_SHADOWS
            shadow_gradient = g;
#endif
        }
#ifdef FEATURE_SHADOWS
        if (!hit.top) {
            shadow_visibility(normal, hit.outside, shadow_gradient, transpose(mat3(v_map_dx, v_map_dy, map_dz)),
                              domain_lo, shadow_steps, visible);
        }
#endif
    }
    // Degenerate UVs (no frame): the plain surface, never a division by zero.
#endif
    vec2 delta = hit_uv - v_uv;  // how far, in the extrusion's UVs, the shown point lies from the fragment's
    Surface surface = material_at(coords, delta);
#if defined(FEATURE_ALPHA) && FEATURE_ALPHA == ALPHA_MASK
    if (surface.alpha < u_alpha_cutoff) {
        discard;
    }
    surface.alpha = 1.0;
#elif !defined(FEATURE_ALPHA)
    surface.alpha = 1.0;
#endif
    if (mapped) {
        normal = mapped_normal(normal, coords, delta, back);
    }
#if !defined(FEATURE_DEBUG_VIEW) && defined(FEATURE_UNLIT)
    frag_color = vec4(srgb_encode(surface.base), surface.alpha);
#elif !defined(FEATURE_DEBUG_VIEW)
    frag_color = vec4(srgb_encode(shade(surface, normal, normalize(u_eye - v_world), visible)), surface.alpha);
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
