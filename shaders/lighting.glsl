// Simple directional lighting: enough to read the relief, nothing physically based.
// u_light_directions point from the surface towards each light (world space, unit length); the
// lights add up, clamped so that a surface is never brighter than its base colour.

uniform vec3 u_light_directions[MAX_LIGHTS];
uniform int u_light_count;
uniform vec4 u_base_color;

const float AMBIENT = 0.25;

float lambert_of(vec3 normal, int light) {
    return max(dot(normal, u_light_directions[light]), 0.0);
}

vec3 shade_lambert(float lambert) {
    return u_base_color.rgb * (AMBIENT + (1.0 - AMBIENT) * min(lambert, 1.0));
}

vec3 shade(vec3 normal) {
    float lambert = 0.0;
    for (int i = 0; i < MAX_LIGHTS; ++i) {
        if (i >= u_light_count) {
            break;
        }
        lambert += lambert_of(normal, i);
    }
    return shade_lambert(lambert);
}
