#version 330 core
// Vertex stage shared by every surface program: positions arrive in world space (node
// transforms are applied on upload), so only the view-projection is needed here.

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_dpdu;   // world units per unit of u (not normalised: it carries the UV scale)
in vec3 in_dpdv;   // world units per unit of v

uniform mat4 u_view_projection;

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec3 v_dpdu;
out vec3 v_dpdv;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_uv = in_uv;
    v_dpdu = in_dpdu;
    v_dpdv = in_dpdv;
    gl_Position = u_view_projection * vec4(in_position, 1.0);
}
