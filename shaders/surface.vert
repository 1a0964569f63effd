#version 330 core
// Vertex stage shared by every surface program: positions arrive in world space (node
// transforms are applied on upload), so only the view-projection is needed here.
//
// With FEATURE_EXTRUSION it also inverts the face's frame, per vertex, as the paper does
// (section 4: "the transformation of the view-ray and light vectors, from modeling space to
// texture space, is performed per-vertex"), and rasterisation interpolates the inverse's rows.
// Map space is x, y in map repetitions and z from the polygon (0) to the extrusion depth (1), so
// the vertex's frame has columns dP/du / tiles.x, dP/dv / tiles.y and -normal * depth, with the
// face's real world-per-UV scale. Where a triangle's three vertex frames agree (a flat face
// whose vertices are its own, as every hard-edged low-poly face's are) the interpolated rows are
// exact; where they differ (smooth normals, UVs stretched unevenly, vertices shared across a
// crease) the inverses blend, which approximates inverting the blended frames. Done per
// fragment, the inverse and its guard (with the march's divisions, since hoisted) made
// llvmpipe's extruded frame 1.06-1.11x slower.

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;

uniform mat4 u_view_projection;

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;

// The material's UV sets, vertex colours and tangents: only those its textures use.
#if UV_SETS > 0
in vec2 in_uv0;
out vec2 v_uv0;
#endif
#if UV_SETS > 1
in vec2 in_uv1;
out vec2 v_uv1;
#endif
#if UV_SETS > 2
in vec2 in_uv2;
out vec2 v_uv2;
#endif
#if UV_SETS > 3
in vec2 in_uv3;
out vec2 v_uv3;
#endif
#ifdef FEATURE_VERTEX_COLORS
in vec4 in_color;
out vec4 v_color;
#endif
#ifdef FEATURE_VERTEX_TANGENTS
in vec4 in_tangent;
out vec4 v_tangent;
#endif

#ifdef FEATURE_EXTRUSION
in vec3 in_dpdu;   // world units per unit of u (not normalised: it carries the UV scale)
in vec3 in_dpdv;   // world units per unit of v

uniform float u_depth;  // extrusion depth in scene units
uniform vec2 u_tiles;   // map repetitions over the unit UV square

out vec3 v_map_dx;   // world-space gradients of map x, y and z: the rows of world-to-map
out vec3 v_map_dy;
out vec3 v_map_dz;
// 1 where the vertex has a frame, 0 where it has none (degenerate UVs; its outputs above are
// zero): interpolated, the weight of the vertices that have one. A fragment divides by it, so a
// triangle with a frameless vertex blends the others' frames alone, and draws the plain surface
// where frameless vertices carry half the weight or more.
out float v_has_frame;
#endif

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_uv = in_uv;
#if UV_SETS > 0
    v_uv0 = in_uv0;
#endif
#if UV_SETS > 1
    v_uv1 = in_uv1;
#endif
#if UV_SETS > 2
    v_uv2 = in_uv2;
#endif
#if UV_SETS > 3
    v_uv3 = in_uv3;
#endif
#ifdef FEATURE_VERTEX_COLORS
    v_color = in_color;
#endif
#ifdef FEATURE_VERTEX_TANGENTS
    v_tangent = in_tangent;
#endif
#ifdef FEATURE_EXTRUSION
    mat3 frame = mat3(in_dpdu / u_tiles.x, in_dpdv / u_tiles.y, -normalize(in_normal) * u_depth);
    float det = determinant(frame);
    bool has_frame = det * det > 1e-12 * dot(frame[0], frame[0]) * dot(frame[1], frame[1]) * dot(frame[2], frame[2]);
    // Degenerate UVs: zero vectors, never a division by zero (the fragment draws the plain surface).
    mat3 world_to_map = has_frame ? inverse(frame) : mat3(0.0);
    mat3 rows = transpose(world_to_map);
    v_map_dx = rows[0];
    v_map_dy = rows[1];
    v_map_dz = rows[2];
    v_has_frame = has_frame ? 1.0 : 0.0;
#endif
    gl_Position = u_view_projection * vec4(in_position, 1.0);
}
