// Simple directional lighting: enough to read the relief, nothing physically based.
// u_light_directions point from the surface towards each light (world space, unit length); the
// lights add up, clamped so that a surface is never brighter than its base colour.

// LIGHT_COUNT is a define, not a uniform: a constant bound lets the compiler unroll the loop.
// Bounded by a uniform, the loop doubled a plain surface's frame on llvmpipe (1024x768, one
// light: 3.8-4.7 ms against 1.9-2.4 ms, measured once against the uniform-bounded loop).

uniform vec3 u_light_directions[MAX_LIGHTS];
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
    for (int i = 0; i < LIGHT_COUNT; ++i) {
        lambert += lambert_of(normal, i);
    }
    return shade_lambert(lambert);
}
