// The glTF material's inputs at a surface point: factors (uniforms) times the textures the
// material has (each a FEATURE_*_TEXTURE define: a material without textures compiles no texture
// reads), read at the point's UV in each texture's own set, after its KHR_texture_transform.
//
// Extruded points (walls, the floor, top faces seen through the march) lie off the fragment's
// own UV: the march says by how much in the extrusion's UV set (delta). Each texture's UVs move
// by the same surface displacement, delta taken into its own set through the screen-space
// Jacobians of both sets, as parallax occlusion mapping offsets every texture it reads. Gradients
// for mipmap selection are the fragment's own, taken before any branch (derivatives need uniform
// control flow), so a texture read at a hit is filtered as the surface there would be.

uniform vec4 u_base_color;          // baseColorFactor, linear
uniform float u_metallic;           // metallicFactor
uniform float u_roughness;          // roughnessFactor
uniform vec3 u_emissive;            // emissiveFactor times KHR_materials_emissive_strength
uniform float u_normal_scale;       // normalTexture.scale
uniform float u_occlusion_strength; // occlusionTexture.strength
uniform float u_alpha_cutoff;       // alphaCutoff (MASK)
uniform int u_extrusion_uv_set;     // the UV set the extrusion map (v_uv) is

// How a texture slot finds its texels: its UV set, its KHR_texture_transform as the two rows of
// a 2 x 3 matrix applied to (u, v, 1), and which axes MIRRORED_REPEAT folds (the sampler clamps
// those: hardware mirroring is not in every API this source targets).
struct TextureSlot {
    vec3 row0;
    vec3 row1;
    int uv_set;
    bvec2 mirror;
};

// A slot's coordinates at this fragment and how fast they move across the screen.
struct SlotCoords {
    vec2 uv;
    vec2 dx;
    vec2 dy;
    mat2 per_extrusion_uv;  // its UV change per unit of the extrusion's UV change
};

#if UV_SETS > 0
in vec2 v_uv0;
#endif
#if UV_SETS > 1
in vec2 v_uv1;
#endif
#if UV_SETS > 2
in vec2 v_uv2;
#endif
#if UV_SETS > 3
in vec2 v_uv3;
#endif
#ifdef FEATURE_VERTEX_COLORS
in vec4 v_color;
#endif
#ifdef FEATURE_VERTEX_TANGENTS
in vec4 v_tangent;
#endif

#ifdef FEATURE_BASE_COLOR_TEXTURE
uniform sampler2D u_base_color_texture;  // sRGB: decoded by the texture unit before filtering
uniform TextureSlot u_base_color_slot;
#endif
#ifdef FEATURE_METALLIC_ROUGHNESS_TEXTURE
uniform sampler2D u_metallic_roughness_texture;
uniform TextureSlot u_metallic_roughness_slot;
#endif
#ifdef FEATURE_NORMAL_TEXTURE
uniform sampler2D u_normal_texture;
uniform TextureSlot u_normal_slot;
#endif
#ifdef FEATURE_OCCLUSION_TEXTURE
uniform sampler2D u_occlusion_texture;
uniform TextureSlot u_occlusion_slot;
#endif
#ifdef FEATURE_EMISSIVE_TEXTURE
uniform sampler2D u_emissive_texture;  // sRGB
uniform TextureSlot u_emissive_slot;
#endif

#if UV_SETS > 0
vec2 uv_of_set(int set) {
    vec2 uv = v_uv0;
#if UV_SETS > 1
    uv = set == 1 ? v_uv1 : uv;
#endif
#if UV_SETS > 2
    uv = set == 2 ? v_uv2 : uv;
#endif
#if UV_SETS > 3
    uv = set == 3 ? v_uv3 : uv;
#endif
    return uv;
}

// Called at the top of main, in uniform control flow.
SlotCoords slot_coords(TextureSlot slot, mat2 extrusion_jacobian_inverse) {
    vec2 raw = uv_of_set(slot.uv_set);
    mat2 linear = mat2(slot.row0.x, slot.row1.x, slot.row0.y, slot.row1.y);  // columns
    vec2 uv = linear * raw + vec2(slot.row0.z, slot.row1.z);
    mat2 per_extrusion_uv = mat2(1.0);
    if (slot.uv_set != u_extrusion_uv_set) {
        per_extrusion_uv = mat2(dFdx(raw), dFdy(raw)) * extrusion_jacobian_inverse;
    }
    return SlotCoords(uv, dFdx(uv), dFdy(uv), linear * per_extrusion_uv);
}

vec4 read_slot(sampler2D image, SlotCoords coords, bvec2 mirror, vec2 delta) {
    vec2 uv = coords.uv + coords.per_extrusion_uv * delta;
    vec2 folded = uv - 2.0 * floor(0.5 * uv);  // [0, 2)
    folded = mix(folded, 2.0 - folded, greaterThan(folded, vec2(1.0)));
    uv = mix(uv, folded, mirror);
    return textureGrad(image, uv, coords.dx, coords.dy);
}
#endif

// Everything the textures need, gathered before any branch.
struct MaterialCoords {
    vec3 position_dx;  // for normal maps without TANGENT
    vec3 position_dy;
#ifdef FEATURE_BASE_COLOR_TEXTURE
    SlotCoords base_color;
#endif
#ifdef FEATURE_METALLIC_ROUGHNESS_TEXTURE
    SlotCoords metallic_roughness;
#endif
#ifdef FEATURE_NORMAL_TEXTURE
    SlotCoords normal;
#endif
#ifdef FEATURE_OCCLUSION_TEXTURE
    SlotCoords occlusion;
#endif
#ifdef FEATURE_EMISSIVE_TEXTURE
    SlotCoords emissive;
#endif
};

MaterialCoords material_coords(vec3 world, vec2 extrusion_uv) {
    MaterialCoords coords;
    coords.position_dx = dFdx(world);
    coords.position_dy = dFdy(world);
#if UV_SETS > 0
    // The extrusion UVs' screen Jacobian, inverted (zero where it is singular: no offset).
    mat2 jacobian = mat2(dFdx(extrusion_uv), dFdy(extrusion_uv));
    float det = determinant(jacobian);
    mat2 inverse_jacobian = abs(det) > 1e-20 ? inverse(jacobian) : mat2(0.0);
#endif
#ifdef FEATURE_BASE_COLOR_TEXTURE
    coords.base_color = slot_coords(u_base_color_slot, inverse_jacobian);
#endif
#ifdef FEATURE_METALLIC_ROUGHNESS_TEXTURE
    coords.metallic_roughness = slot_coords(u_metallic_roughness_slot, inverse_jacobian);
#endif
#ifdef FEATURE_NORMAL_TEXTURE
    coords.normal = slot_coords(u_normal_slot, inverse_jacobian);
#endif
#ifdef FEATURE_OCCLUSION_TEXTURE
    coords.occlusion = slot_coords(u_occlusion_slot, inverse_jacobian);
#endif
#ifdef FEATURE_EMISSIVE_TEXTURE
    coords.emissive = slot_coords(u_emissive_slot, inverse_jacobian);
#endif
    return coords;
}

// The material at the point delta (extrusion UV units) from the fragment's own.
Surface material_at(MaterialCoords coords, vec2 delta) {
    Surface surface = Surface(u_base_color.rgb, u_base_color.a, u_metallic, u_roughness, 1.0, u_emissive);
#ifdef FEATURE_BASE_COLOR_TEXTURE
    vec4 base = read_slot(u_base_color_texture, coords.base_color, u_base_color_slot.mirror, delta);
    surface.base *= base.rgb;
    surface.alpha *= base.a;
#endif
#ifdef FEATURE_VERTEX_COLORS
    surface.base *= v_color.rgb;
    surface.alpha *= v_color.a;
#endif
#ifdef FEATURE_METALLIC_ROUGHNESS_TEXTURE
    vec4 mr = read_slot(u_metallic_roughness_texture, coords.metallic_roughness, u_metallic_roughness_slot.mirror, delta);
    surface.roughness *= mr.g;
    surface.metallic *= mr.b;
#endif
#ifdef FEATURE_OCCLUSION_TEXTURE
    float occluded = read_slot(u_occlusion_texture, coords.occlusion, u_occlusion_slot.mirror, delta).r;
    surface.occlusion = 1.0 + u_occlusion_strength * (occluded - 1.0);
#endif
#ifdef FEATURE_EMISSIVE_TEXTURE
    surface.emissive *= read_slot(u_emissive_texture, coords.emissive, u_emissive_slot.mirror, delta).rgb;
#endif
    return surface;
}

// The normal map's normal at delta, around the (already side-corrected) normal. back: a
// double-sided material seen from behind, whose whole tangent frame turns round with its
// normal (as the Khronos sample viewer turns it), so the back shows the front's relief negated.
vec3 mapped_normal(vec3 side_normal, MaterialCoords coords, vec2 delta, bool back) {
#ifdef FEATURE_NORMAL_TEXTURE
    vec3 n = back ? -side_normal : side_normal;
    vec3 t = read_slot(u_normal_texture, coords.normal, u_normal_slot.mirror, delta).xyz * 2.0 - 1.0;
    t.xy *= u_normal_scale;
#ifdef FEATURE_VERTEX_TANGENTS
    vec3 tangent = v_tangent.xyz - n * dot(n, v_tangent.xyz);
    float handedness = v_tangent.w < 0.0 ? -1.0 : 1.0;
#else
    // dP/du and dP/dv of the normal texture's UVs from screen derivatives; +Y of a glTF normal
    // map is up the image, towards -v, so the bitangent is the side of cross(n, T) that -dP/dv is
    // on (mirrored UVs turn it round, as MikkTSpace's sign would).
    vec2 uv_dx = coords.normal.dx;
    vec2 uv_dy = coords.normal.dy;
    float det = uv_dx.x * uv_dy.y - uv_dy.x * uv_dx.y;
    if (abs(det) <= 1e-20) {
        return side_normal;  // degenerate UVs: no frame to map with
    }
    vec3 dp_du = (uv_dy.y * coords.position_dx - uv_dx.y * coords.position_dy) / det;
    vec3 dp_dv = (uv_dx.x * coords.position_dy - uv_dy.x * coords.position_dx) / det;
    vec3 tangent = dp_du - n * dot(n, dp_du);
    float handedness = dot(cross(n, tangent), -dp_dv) < 0.0 ? -1.0 : 1.0;
#endif
    float length_sq = dot(tangent, tangent);
    if (length_sq <= 1e-30) {
        return side_normal;
    }
    tangent *= inversesqrt(length_sq);
    vec3 bitangent = handedness * cross(n, tangent);
    vec3 mapped = tangent * t.x + bitangent * t.y + n * t.z;
    float mapped_sq = dot(mapped, mapped);
    if (mapped_sq <= 1e-30) {
        return side_normal;
    }
    mapped *= inversesqrt(mapped_sq);
    return back ? -mapped : mapped;
#else
    return side_normal;
#endif
}
