// Simple directional lighting: enough to read the relief, nothing physically based.
// u_light_direction points from the surface towards the light (world space, unit length).

uniform vec3 u_light_direction;
uniform vec4 u_base_color;

const float AMBIENT = 0.25;

vec3 shade(vec3 normal) {
    float lambert = max(dot(normal, u_light_direction), 0.0);
    return u_base_color.rgb * (AMBIENT + (1.0 - AMBIENT) * lambert);
}
